# Every DIGITAL_EYE_* setting of the service (docs/api.md#configuration). One uvicorn
# worker per pod with two search threads: scale with replicas, not workers.
apiVersion: v1
kind: ConfigMap
metadata:
  name: digital-eye
  labels:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
data:
  DIGITAL_EYE_HOST: "0.0.0.0"
  DIGITAL_EYE_PORT: "8000"
  DIGITAL_EYE_WORKERS: "1"
  DIGITAL_EYE_THREADS: "2"
  DIGITAL_EYE_MAX_PENDING: "32"
  DIGITAL_EYE_REQUEST_TIMEOUT_S: "30"
  DIGITAL_EYE_MAX_BODY_BYTES: "20000000"
  DIGITAL_EYE_LOG_LEVEL: "info"
  OMP_NUM_THREADS: "1"
