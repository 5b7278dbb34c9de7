apiVersion: apps/v1
kind: Deployment
metadata:
  name: digital-eye
spec:
  replicas: 1
  strategy:
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    spec:
      containers:
        - name: api
          resources:
            requests:
              cpu: 500m
              memory: 384Mi
            limits:
              memory: 768Mi
