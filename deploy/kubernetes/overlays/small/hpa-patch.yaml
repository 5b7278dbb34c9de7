apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: digital-eye
spec:
  minReplicas: 1
  maxReplicas: 3
