apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: gsh
  labels:
    app.kubernetes.io/name: gsh
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: gsh
