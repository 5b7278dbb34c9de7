# Production: its own namespace (Pod Security "restricted" enforced), three replicas at
# least, up to thirty on CPU, an Ingress in front, the image from a registry.
# `kubectl apply -k deploy/kubernetes/overlays/production`
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: digital-eye
resources:
  - namespace.yaml
  - ../../base
  - ingress.yaml
images:
  - name: digital-eye
    newName: registry.example.com/digital-eye
    newTag: "0.1.0"
patches:
  - path: deployment-patch.yaml
  - path: hpa-patch.yaml
