# One small replica (half a core requested, one search thread) that may grow to three:
# a test or staging namespace. `kubectl apply -k deploy/kubernetes/overlays/small`
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: digital-eye-small
resources:
  - ../../base
patches:
  - path: deployment-patch.yaml
  - path: hpa-patch.yaml
  - path: configmap-patch.yaml
