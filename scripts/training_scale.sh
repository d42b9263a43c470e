#!/usr/bin/env bash
# Peak memory and time of gsh-train against the sample count (issue 16; README, "Training past one
# machine's kernel matrix"). Makes jittered point-file copies of a mesh collection once
# (scripts/mesh_to_points.py --copies), then trains ESF models on subsets of N of them, one
# sample per file (--point-files as-is), under /usr/bin/time -v:
#
#   bash scripts/training_scale.sh [DATA] [N ...]      (default: ../shared/data/psb-dev 2000 8000 32000 64000)
#
# Each N runs with --svm auto (exact up to 10,000 samples, linear above); N <= 10,000 runs again
# with --svm linear for the comparison. Prints one line per run: N, path, peak RSS, wall time, the
# SVM stage's time and the model's cross-validation accuracy (over jittered copies of the same
# meshes, so optimistic: a scale measurement, not an accuracy one). Work files in $WORK
# (default /tmp/gsh-scale).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
data=${1:-$here/../shared/data/psb-dev}
shift || true
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(2000 8000 32000 64000)
work=${WORK:-/tmp/gsh-scale}
train=$here/build/release/models/gsh-train
[ -x "$train" ] || { echo "build first: make build" >&2; exit 1; }
max=0
for n in "${sizes[@]}"; do [ "$n" -gt "$max" ] && max=$n; done
meshes=$(find -L "$data" -mindepth 2 -maxdepth 2 \( -name '*.obj' -o -name '*.off' \) | wc -l)
copies=$(( (max + meshes - 1) / meshes ))
if [ ! -f "$work/copies-$copies.done" ]; then
  rm -rf "$work/copies"
  python3 "$here/scripts/mesh_to_points.py" "$data" "$work/copies" --points 512 --copies "$copies"
  touch "$work/copies-$copies.done"
fi
printf '%-7s %-7s %10s %9s %9s %7s\n' samples svm peak_MB wall_s svm_s cv  # svm_s: kernel, search, calibration
for n in "${sizes[@]}"; do
  per_mesh=$(( (n + meshes - 1) / meshes ))
  subset=$work/subset-$n
  rm -rf "$subset"
  for class in "$work"/copies/*/; do
    name=$(basename "$class")
    mkdir -p "$subset/$name"
    for mesh in $(ls "$class" | sed 's/_[0-9]*\.xyz$//' | sort -u); do
      for ((k = 0; k < per_mesh; ++k)); do ln -s "$class/${mesh}_$k.xyz" "$subset/$name/"; done
    done
  done
  paths=(auto)
  [ "$n" -le 10000 ] && paths+=(linear)
  for svm in "${paths[@]}"; do
    log=$work/train-$n-$svm.log
    /usr/bin/time -v "$train" --data "$subset" --out "$work/model-$n-$svm.gshm" --descriptor esf \
      --point-files as-is --no-cache --svm "$svm" > "$log" 2>&1
    rss=$(awk -F': ' '/Maximum resident/ {printf "%.0f", $2 / 1024}' "$log")
    wall=$(awk -F': ' '/Elapsed/ {n = split($2, t, ":"); s = 0; for (i = 1; i <= n; ++i) s = s * 60 + t[i]; print s}' "$log")
    # kernel distances + SVM search + calibration: the stages after the descriptors
    svm_s=$(tr '\r' '\n' < "$log" | grep -E '^ *(kernel distances|SVM search|calibration) .*\([0-9.]+ s\) *$' |
      grep -oE '\([0-9.]+ s\) *$' | tr -d '(s )' | awk '{s += $1} END {printf "%.1f", s}')
    cv=$(awk '$1 == "CV" {print $2}' "$log")
    samples=$(awk '$1 == "samples" {print $2}' "$log")
    printf '%-7s %-7s %10s %9s %9s %7s\n' "${samples:-$n}" "$svm" "$rss" "$wall" "${svm_s:-?}" "${cv:-?}"
  done
done
