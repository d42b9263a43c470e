#!/usr/bin/env bash
# FaultsE2e.SigtermUnderLoad* made to run under CPU contention: RUNS runs (21), three at a time,
# beside six CPU-bound loops on the machine's cores. Prints how many passed; exits non-zero if any
# failed (their logs stay in $TMPDIR/gsh-sigterm-<n>.log). README, "Faults".
#   bash tests/reliability/sigterm_contention.sh [build/release]
set -uo pipefail
build="${1:-build/release}"
test_bin="$build/tests/e2e/faults_e2e_test"
[ -x "$test_bin" ] || { echo "no $test_bin (make build first)"; exit 2; }
runs="${RUNS:-21}"
loops=()
for _ in 1 2 3 4 5 6; do ( while :; do :; done ) & loops+=($!); done
trap 'kill "${loops[@]}" 2>/dev/null' EXIT
pass=0 fail=0 n=0
while [ "$n" -lt "$runs" ]; do
  pids=()
  for _ in 1 2 3; do
    [ "$n" -ge "$runs" ] && break
    n=$((n + 1))
    "$test_bin" --gtest_filter='*SigtermUnderLoad*' >"${TMPDIR:-/tmp}/gsh-sigterm-$n.log" 2>&1 &
    pids+=($!)
  done
  for p in "${pids[@]}"; do
    if wait "$p"; then pass=$((pass + 1)); else fail=$((fail + 1)); fi
  done
done
echo "sigterm under contention: $pass of $((pass + fail)) runs passed"
[ "$fail" -eq 0 ]
