apiVersion: v1
kind: Service
metadata:
  name: digital-eye
  labels:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
