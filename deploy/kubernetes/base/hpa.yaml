# Scale on CPU: a search is CPU-bound, so CPU per pod is the load (docs/deploy.md, sizing).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: digital-eye
  labels:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: digital-eye
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Percent
          value: 100
          periodSeconds: 30
