# Sharded training, step 3 of 3: the fit. gsh-train without --shard reads every sample's features
# from the cache (its summary line says "0 misses" when the shards wrote them all; anything
# missing it computes itself), trains the codebook, the SVM and the OOD calibration, and writes
# /work/models/model.gshm: the bundle one process would write from the same flags.
# Start it when job/gsh-train-descriptors is complete. Memory: the SVM's kernel matrix grows with
# the square of the sample count (psb-dev: 2124 samples, 240 MB peak).
apiVersion: batch/v1
kind: Job
metadata:
  name: gsh-train-fit
  labels:
    app.kubernetes.io/name: gsh
    app.kubernetes.io/component: training
spec:
  backoffLimit: 2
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
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: gsh-train
          image: gsh:dev
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "-c"]
          args:
            - mkdir -p /work/models && exec gsh-train $TRAIN_FLAGS --threads "$CPUS" --out /work/models/model.gshm
          env:
            - name: TRAIN_FLAGS
              valueFrom:
                configMapKeyRef:
                  name: gsh-training
                  key: TRAIN_FLAGS
            - name: CPUS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 8Gi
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
