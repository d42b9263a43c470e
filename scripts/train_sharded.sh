#!/usr/bin/env bash
# Sharded training on one machine, the flow the Kubernetes Jobs of docker/k8s/training run:
# N `gsh-train --shard i/N` processes at once on one feature cache, for the local features (the
# codebook needs every object's) and then for the descriptors; then the fit, which reads every
# sample from the cache and writes the bundle a single process would (byte for byte).
#
# Usage: bash scripts/train_sharded.sh N GSH-TRAIN-FLAGS...   (after `make build`)
#   e.g. bash scripts/train_sharded.sh 2 --data ../shared/data/psb-dev --out my.gshm \
#          --descriptor gsh,esf --with-codebook --types 7 --bins 10
# The flags are the fit's; each shard gets the same ones without --out (the cache is
# --cache / GSH_CACHE_DIR, default ~/.cache/gsh) and, unless --threads is given, one thread.
# GSH_TRAIN overrides the binary; shard logs go to GSH_SHARD_LOGS (default a temporary directory).
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
if (($# < 2)) || ! [[ $1 =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: bash scripts/train_sharded.sh N GSH-TRAIN-FLAGS... (with --out)" >&2
  exit 2
fi
n=$1
shift
train="${GSH_TRAIN:-$repo/build/release/models/gsh-train}"
[[ -x $train ]] || { echo "train_sharded: no $train (run make build)" >&2; exit 2; }

shard_flags=() fit_flags=() has_out=0 has_threads=0
while (($#)); do
  case $1 in
    --out) [[ $# -ge 2 ]] || { echo "train_sharded: --out needs a value" >&2; exit 2; }
           fit_flags+=("$1" "$2"); has_out=1; shift 2; continue ;;
    --out=*) fit_flags+=("$1"); has_out=1; shift; continue ;;
    --shard|--shard=*|--shard-stage|--shard-stage=*) echo "train_sharded: $1 is set here" >&2; exit 2 ;;
    --threads|--threads=*) has_threads=1 ;;
  esac
  shard_flags+=("$1")
  fit_flags+=("$1")
  shift
done
((has_out)) || { echo "train_sharded: give --out MODEL" >&2; exit 2; }
((has_threads)) || shard_flags+=(--threads 1)

logs="${GSH_SHARD_LOGS:-$(mktemp -d -t gsh-shards.XXXXXX)}"
mkdir -p "$logs"
start=$SECONDS
for stage in local-features descriptors; do
  pids=()
  for ((i = 0; i < n; i++)); do
    "$train" "${shard_flags[@]}" --shard "$i/$n" --shard-stage "$stage" >"$logs/shard-$i-$stage.log" 2>&1 &
    pids+=($!)
  done
  failed=0
  for ((i = 0; i < n; i++)); do
    if ! wait "${pids[$i]}"; then
      echo "train_sharded: shard $i/$n ($stage) failed; its log, $logs/shard-$i-$stage.log:" >&2
      tail -n 5 "$logs/shard-$i-$stage.log" >&2
      failed=1
    fi
  done
  ((failed == 0)) || exit 1
  echo "train_sharded: $n shards, $stage: done at $((SECONDS - start)) s (logs in $logs)"
done
"$train" "${fit_flags[@]}"
echo "train_sharded: fitted at $((SECONDS - start)) s"
