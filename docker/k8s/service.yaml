# Headless: DNS for gsh.<namespace>.svc answers every ready pod's address, so gRPC clients balance
# per request themselves (target dns:///gsh.<namespace>.svc.cluster.local:50051 with the
# round_robin policy). A ClusterIP Service would balance per connection only: kube-proxy is L4,
# and HTTP/2 carries all of a client's calls on one connection. With a service mesh or a gRPC
# ingress (L7), drop clusterIP: None.
apiVersion: v1
kind: Service
metadata:
  name: gsh
  labels:
    app.kubernetes.io/name: gsh
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: gsh
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: kubernetes.io/h2c
    - name: metrics
      port: 9464
      targetPort: metrics
      appProtocol: http
