apiVersion: v1
kind: ConfigMap
metadata:
  name: digital-eye
data:
  DIGITAL_EYE_THREADS: "1"
  DIGITAL_EYE_MAX_PENDING: "16"
