# kubectl apply -k docker/k8s   (set the image to the one you pushed first)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: gsh
    newName: registry.example.com/gsh
    newTag: "0.1.0"
