apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: digital-eye
spec:
  minReplicas: 3
  maxReplicas: 30
