# The digital-eye HTTP service on Kubernetes: render with `kubectl kustomize` (or apply an
# overlay: `kubectl apply -k deploy/kubernetes/overlays/production`). See docs/deploy.md.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - configmap.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: digital-eye
    newTag: "0.1.0"
