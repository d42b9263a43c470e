# Sharded training (issue 16): the volume every training pod mounts at /work, and the flags every
# one of them runs gsh-train with. Apply this first, copy the data set into /work/data (one folder
# per class), then run the three Jobs in order (README "Training on Kubernetes"):
#   1-local-features.yaml, 2-descriptors.yaml (Indexed Jobs, one pod per shard), 3-fit.yaml.
# Their image is gsh:dev, the server's: name the one you pushed (sed, or a kustomize overlay).
# /work/cache is the feature cache the shards write and the fit reads; /work/models gets the bundle.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: gsh-training
  labels:
    app.kubernetes.io/name: gsh
    app.kubernetes.io/component: training
spec:
  # Every shard pod writes at once, on whichever node it runs: a ReadWriteMany class (NFS,
  # CephFS, EFS, Filestore...). The cache takes ~15 KB a sample (psb-dev: 2124 samples, 32 MB).
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 50Gi
---
apiVersion: v1
kind: ConfigMap
metadata:
  name: gsh-training
  labels:
    app.kubernetes.io/name: gsh
    app.kubernetes.io/component: training
data:
  # The same flags for the shards and the fit (the cache keys hold every parameter: a shard run
  # with other flags computes samples the fit never reads). These make models/default.gshm.
  TRAIN_FLAGS: >-
    --data /work/data --cache /work/cache --descriptor gsh,esf --with-codebook
    --types 7 --bins 10 --views both --points 2048 --svm linear --seed 1
  # Must equal completions and parallelism of both Indexed Jobs.
  SHARDS: "4"
