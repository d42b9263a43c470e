# Sharded training, step 1 of 3: each shard tests its point files and computes the local
# features the codebook is trained on (nothing for models without one).
# Indexed: pod i runs `gsh-train --shard i/SHARDS`, objects i, i + SHARDS, ... of the data set.
# Start it when the data set is on the volume; `kubectl wait --for=condition=complete job/gsh-train-local-features --timeout=24h`.
apiVersion: batch/v1
kind: Job
metadata:
  name: gsh-train-local-features
  labels:
    app.kubernetes.io/name: gsh
    app.kubernetes.io/component: training
spec:
  completionMode: Indexed
  completions: 4   # = SHARDS in volume.yaml
  parallelism: 4   # fewer is fine: the shards are independent within a step
  backoffLimit: 8  # a retried shard reads what it had written (the cache) and goes on
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: gsh
        app.kubernetes.io/component: training
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001  # the volume writable by the image's user
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: gsh-train
          image: gsh:dev  # the server's image: it holds gsh-train too
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "-c"]
          # JOB_COMPLETION_INDEX is set by Kubernetes in the pods of an Indexed Job.
          args:
            - exec gsh-train $TRAIN_FLAGS --threads "$CPUS" --shard "$JOB_COMPLETION_INDEX/$SHARDS" --shard-stage local-features
          env:
            - name: TRAIN_FLAGS
              valueFrom:
                configMapKeyRef:
                  name: gsh-training
                  key: TRAIN_FLAGS
            - name: SHARDS
              valueFrom:
                configMapKeyRef:
                  name: gsh-training
                  key: SHARDS
            - name: CPUS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: work
              mountPath: /work
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: gsh-training
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
