# gsh-server replicas: stateless, the model baked into the image (/models/default.gshm).
# Another bundle: mount it (a volume from a ConfigMap is too small for most bundles; use a PVC or
# an init container that fetches it) and set GSH_MODEL to its path.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gsh
  labels:
    app.kubernetes.io/name: gsh
    app.kubernetes.io/component: server
spec:
  replicas: 2  # the HorizontalPodAutoscaler takes over from here
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: gsh
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: gsh
        app.kubernetes.io/component: server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      # preStop 5 s + drain (GSH_DRAIN_SECONDS 10) + ~2 s stopping the metrics endpoint, with margin.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: gsh
          image: gsh:dev  # kustomization.yaml renames it to your registry's
          imagePullPolicy: IfNotPresent
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          env:
            # One pipeline worker per CPU of the limit: 0 would count the node's cores.
            - name: GSH_WORKERS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
            - name: GSH_DRAIN_SECONDS
              value: "10"
            - name: GSH_LOG_FORMAT
              value: json
          # Requests = limits for CPU: a request is CPU-bound for its whole run, and the HPA's
          # utilisation is measured against the request.
          resources:
            requests:
              cpu: "2"
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1Gi
          # Health is answered on gRPC's own threads, never queued behind pipeline work.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc:
              port: 50051
              service: gsh.v1.Classifier
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            # Keep serving while the endpoint removal reaches clients and proxies; SIGTERM follows.
            preStop:
              exec:
                command: ["sleep", "5"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 16Mi
