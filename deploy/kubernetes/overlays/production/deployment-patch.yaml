apiVersion: apps/v1
kind: Deployment
metadata:
  name: digital-eye
spec:
  replicas: 3
  template:
    spec:
      containers:
        - name: api
          resources:
            requests:
              cpu: "2"
              memory: 768Mi
            limits:
              memory: 1536Mi
