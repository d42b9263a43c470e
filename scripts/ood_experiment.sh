#!/usr/bin/env bash
# The held-out-class measurement of the OOD score (issue 13). The 12 psb-dev classes are taken in
# 4 groups of 3 (alphabetical order). For each group and each half: train on the even-numbered
# (half "even") or odd-numbered ("odd") objects of the other 9 classes (complete cloud + 12 views
# each, as gsh-train does by default), then classify, as partial views, the other half of those
# 9 classes (known: how many are wrongly flagged unknown) and every object of the 3 held-out
# classes (unknown: how many are flagged), and the OOD score's ROC area between the two. The last
# row totals every run: one half alone says as much about which objects fell on which side as
# about the calibration.
#
#   bash scripts/ood_experiment.sh [DATA] [DESCRIPTOR]   # defaults ../shared/data/psb-dev, gsh,esf (as the default model)
#
# Environment: BIN (build/release/models), OUT (a temporary directory), THRESHOLD (the bundle's
# --unknown-threshold, 0.95), TRAIN_FLAGS (more gsh-train flags, e.g. "--svm exact"), TEST_FLAGS
# (more gsh-eval flags for the views tested, e.g. "--test-view-holes 0.2"), HALVES
# ("even odd"; "even" alone is the measurement of before), VISIBILITY (how a mesh's views are
# made, for training and test alike: mesh, gsh-train's default, or hpr, the README's figures).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=$(realpath "${1:-../shared/data/psb-dev}")
DESCRIPTOR=${2:-gsh,esf}
BIN=${BIN:-build/release/models}
THRESHOLD=${THRESHOLD:-0.95}
OUT=${OUT:-$(mktemp -d)}
HALVES=${HALVES:-even odd}
VISIBILITY=${VISIBILITY:-mesh}
mapfile -t CLASSES < <(find "$DATA" -mindepth 1 -maxdepth 1 -type d -printf '%f\n' | sort)
if (( ${#CLASSES[@]} < 6 )); then
  echo "ood_experiment: $DATA has ${#CLASSES[@]} class folders; at least 6 are needed" >&2
  exit 2
fi
printf '| trained on | held-out classes | known views flagged | unknown views flagged | ROC area | known accuracy |\n|---|---|---|---|---|---|\n'
totals=(0 0 0 0)
aucs=()
for half in $HALVES; do
  case $half in even) parity=0 ;; odd) parity=1 ;; *) echo "ood_experiment: HALVES: even or odd, not $half" >&2; exit 2 ;; esac
  for ((g = 0; g + 2 < ${#CLASSES[@]}; g += 3)); do
    held=("${CLASSES[@]:g:3}")
    dir="$OUT/$half-group$g"
    rm -rf "$dir"
    mkdir -p "$dir/train" "$dir/test"
    for c in "${CLASSES[@]}"; do
      mkdir -p "$dir/test/$c"
      is_held=0
      for h in "${held[@]}"; do [[ $h == "$c" ]] && is_held=1; done
      [[ $is_held == 0 ]] && mkdir -p "$dir/train/$c"
      i=0
      while IFS= read -r f; do
        if [[ $is_held == 0 && $((i % 2)) == "$parity" ]]; then
          ln -s "$f" "$dir/train/$c/"
        else
          ln -s "$f" "$dir/test/$c/"
        fi
        i=$((i + 1))
      done < <(find "$DATA/$c" -maxdepth 1 -type f \( -name '*.obj' -o -name '*.off' -o -name '*.ply' -o -name '*.stl' \) | sort)
    done
    "$BIN/gsh-train" --data "$dir/train" --out "$dir/model.gshm" --descriptor "$DESCRIPTOR" --no-cache \
        --unknown-threshold "$THRESHOLD" --visibility "$VISIBILITY" ${TRAIN_FLAGS:-} > "$dir/train.log" 2>&1
    "$BIN/gsh-eval" --model "$dir/model.gshm" --data "$dir/test" --views partial --test-visibility "$VISIBILITY" \
        ${TEST_FLAGS:-} > "$dir/eval.log" 2>&1
    known=$(grep '^ood .*threshold' "$dir/eval.log" | sed 's/.*known classes flagged unknown //')
    unknown=$(grep '^ood .*unknown classes flagged' "$dir/eval.log" | sed 's/.*unknown classes flagged unknown //')
    auc=$(grep '^ood .*ROC area' "$dir/eval.log" | awk '{print $NF}')
    aucs+=("$auc")
    accuracy=$(awk '/^accuracy/ {print $2}' "$dir/eval.log")
    printf '| %s | %s | %s | %s | %s | %s |\n' "$half" "$(IFS=,; echo "${held[*]}")" "$known" "$unknown" "$auc" "$accuracy"
    # "72/696 (0.103)": flagged and total
    read -r kf kt < <(sed 's|^\([0-9]*\)/\([0-9]*\).*|\1 \2|' <<< "$known")
    read -r uf ut < <(sed 's|^\([0-9]*\)/\([0-9]*\).*|\1 \2|' <<< "$unknown")
    totals=($((totals[0] + kf)) $((totals[1] + kt)) $((totals[2] + uf)) $((totals[3] + ut)))
  done
done
fraction() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%d/%d (%.3f)", a, b, (b > 0 ? a / b : 0) }'; }
mean_auc=$(printf '%s\n' "${aucs[@]}" | awk '{ s += $1; n++ } END { if (n > 0) printf "mean %.3f", s / n }')
printf '| all | | %s | %s | %s | |\n' "$(fraction "${totals[0]}" "${totals[1]}")" "$(fraction "${totals[2]}" "${totals[3]}")" "$mean_auc"
echo "logs and models: $OUT" >&2
