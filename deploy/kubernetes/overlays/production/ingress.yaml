# ingress-nginx in front of the Service: bodies up to the service's 20 MB, and a request
# that met a failed or closing pod is sent to another one (it is idempotent: a search).
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: digital-eye
  labels:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
  annotations:
    nginx.ingress.kubernetes.io/proxy-body-size: "20m"
    nginx.ingress.kubernetes.io/proxy-request-buffering: "on"
    nginx.ingress.kubernetes.io/proxy-next-upstream: "error timeout http_502 http_503 non_idempotent"
    nginx.ingress.kubernetes.io/proxy-next-upstream-tries: "3"
    nginx.ingress.kubernetes.io/proxy-read-timeout: "60"
spec:
  ingressClassName: nginx
  rules:
    - host: digital-eye.example.com
      http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: digital-eye
                port:
                  name: http
