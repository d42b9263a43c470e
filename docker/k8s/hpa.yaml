# Each request keeps one worker, i.e. one CPU, busy: CPU utilisation tracks load directly.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: gsh
  labels:
    app.kubernetes.io/name: gsh
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: gsh
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
