#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-19, address+undefined sanitizers, coverage on our libraries)
# and runs each: first a replay of its seed corpus (a regression check), then FUZZ_SECONDS of
# fuzzing on a copy of that corpus, so the repository is never written to. Fails, naming the
# target and the reproducer, on any crash, sanitizer report, leak, hang (> 10 s) or out-of-memory.
#
#   BUILD_DIR      build folder (default build/fuzz)
#   FUZZ_SECONDS   fuzzing time per target (default 60; 0 = replay the seeds only)
#   FUZZ_JOBS      targets run at once (default: the number of cores)
#   FUZZ_TARGETS   which targets (default: all)
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
build="$(realpath -m "${BUILD_DIR:-build/fuzz}")"
seconds="${FUZZ_SECONDS:-60}"
jobs="${FUZZ_JOBS:-$(nproc)}"
all_targets=(fuzz_pcd fuzz_ply fuzz_obj fuzz_off fuzz_stl fuzz_xyz fuzz_request fuzz_bundle)
read -r -a targets <<<"${FUZZ_TARGETS:-${all_targets[*]}}"

for tool in clang++-19 ninja; do
  command -v "$tool" >/dev/null || { echo "fuzz: $tool missing; run: bash scripts/setup.sh fuzz" >&2; exit 1; }
done

# Boost 1.74's MPL (under PCL's headers) trips clang >= 16's enum-constexpr-conversion error.
start=$SECONDS
mkdir -p "$build"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-19 \
  -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link -Wno-enum-constexpr-conversion" \
  -DGSH_SANITIZE=address -DGSH_FUZZ=ON -DGSH_BUILD_TESTS=OFF >"$build/configure.log" 2>&1 ||
  { cat "$build/configure.log" >&2; exit 1; }
cmake --build "$build" --target "${targets[@]}"
echo "fuzz: build took $((SECONDS - start)) s"

symbolizer=/usr/lib/llvm-19/bin/llvm-symbolizer
[ -x "$symbolizer" ] || symbolizer="$(command -v llvm-symbolizer || true)"
export ASAN_SYMBOLIZER_PATH="$symbolizer"
export ASAN_OPTIONS="abort_on_error=1:halt_on_error=1:detect_leaks=1:symbolize=1:strict_string_checks=1"
export LSAN_OPTIONS="suppressions=$root/tests/sanitizer.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"

out="$build/fuzz-out"  # logs and artifacts, kept after the run
rm -rf "$out" && mkdir -p "$out"
# The corpus copies and the targets' scratch files (GSH_FUZZ_SCRATCH), in memory when possible.
tmp_base="${TMPDIR:-/tmp}"
[ -d /dev/shm ] && [ -w /dev/shm ] && tmp_base=/dev/shm
scratch="$(mktemp -d "$tmp_base/gsh-fuzz.XXXXXX")"
trap 'rm -rf "$scratch"' EXIT
export GSH_FUZZ_SCRATCH="$scratch/files"
mkdir -p "$GSH_FUZZ_SCRATCH"

max_len() {
  case "$1" in
    fuzz_request | fuzz_bundle) echo 8192 ;;  # above the 300-point limit, a whole small bundle
    *) echo 4096 ;;
  esac
}

# Runs one target; writes $out/<target>.status (0 = clean) and .summary.
run_target() {
  local t="$1" bin="$build/tests/fuzz/$1" corpus="$scratch/$1" art="$out/$1-artifacts"
  local log="$out/$t.log"
  mkdir -p "$corpus" "$art"
  cp "$root/tests/fuzz/corpus/$t"/* "$corpus/"
  local common=(-timeout=10 -rss_limit_mb=2048 -max_len="$(max_len "$t")" -artifact_prefix="$art/")
  local status=0
  { echo "== replay"; "$bin" "${common[@]}" -runs=0 "$corpus"; } >"$log" 2>&1 || status=$?
  if [ "$status" -eq 0 ] && [ "$seconds" -gt 0 ]; then
    { echo "== fuzz"; "$bin" "${common[@]}" -max_total_time="$seconds" -print_final_stats=1 "$corpus"; } \
      >>"$log" 2>&1 || status=$?
  fi
  # A crash inside PCL (uninstrumented) may come from an earlier input's damage: keep
  # the corpus that led to it.
  [ "$status" -eq 0 ] || mv "$corpus" "$out/$t-corpus"
  local execs rate cov
  execs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || true)"
  rate="$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || true)"
  cov="$(grep -o 'cov: [0-9]* ft: [0-9]* corp: [0-9]*/[0-9a-zA-Z]*' "$log" | tail -1 || true)"
  printf '%-13s %-5s execs %-8s exec/s %-6s %s\n' "$t" "$([ "$status" -eq 0 ] && echo ok || echo FAIL)" \
    "${execs:--}" "${rate:--}" "${cov:--}" >"$out/$t.summary"
  echo "$status" >"$out/$t.status"
}

start=$SECONDS
running=0
for t in "${targets[@]}"; do
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
  run_target "$t" &
  running=$((running + 1))
done
wait
echo "fuzz: runs took $((SECONDS - start)) s (${seconds} s per target, $jobs at once)"

failed=0
for t in "${targets[@]}"; do
  status="$(cat "$out/$t.status" 2>/dev/null || echo "no status")"
  cat "$out/$t.summary" 2>/dev/null || true
  if [ "$status" != 0 ]; then
    failed=1
    echo "fuzz: $t FAILED (exit $status); log $out/$t.log" >&2
    tail -n 40 "$out/$t.log" | sed 's/^/  | /' >&2
    for a in "$out/$t-artifacts"/*; do
      [ -e "$a" ] && echo "fuzz: $t reproducer: $a  (rerun: $build/tests/fuzz/$t $a)" >&2
    done
    echo "fuzz: $t corpus of the failed run: $out/$t-corpus" >&2
  fi
done
exit "$failed"
