# A node drain evicts at most one pod at a time; the others keep serving.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: digital-eye
  labels:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
spec:
  maxUnavailable: 1
  unhealthyPodEvictionPolicy: AlwaysAllow
  selector:
    matchLabels:
      app.kubernetes.io/name: digital-eye
      app.kubernetes.io/component: api
