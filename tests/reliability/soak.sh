#!/usr/bin/env bash
# Load and soak on loopback with gsh-client bench against the real gsh-server on the default model.
#   phase 1 (soak):     --concurrency 32 for SOAK_SECONDS (default 300) on a server whose queue
#                       holds every caller: every call must succeed. The server's resident memory
#                       (VmRSS) is sampled every 5 s; after the warm-up (the first WARMUP_SECONDS,
#                       default 30) it must grow by less than 10%.
#   phase 2 (overload): --concurrency 32 for OVERLOAD_SECONDS (default 30) on a server with the
#                       default queue (2 x workers): the only error allowed is RESOURCE_EXHAUSTED,
#                       and some calls must still succeed.
# Prints p50/p99 and the memory figures, writes them to $OUT (default build/soak), exits non-zero
# on any failed check. Usage: make soak  (or: bash tests/reliability/soak.sh [BUILD_DIR])
set -euo pipefail
cd "$(dirname "$0")/../.."

build="${1:-build/release}"
server_bin="$build/server/gsh-server"
client_bin="$build/client/gsh-client"
model="${GSH_MODEL:-models/default.gshm}"
soak_seconds="${SOAK_SECONDS:-300}"
warmup_seconds="${WARMUP_SECONDS:-30}"
overload_seconds="${OVERLOAD_SECONDS:-30}"
out="${OUT:-build/soak}"
cloud="${SOAK_CLOUD:-../shared/data/psb-dev/Cup/D00035.obj}"
[ -f "$cloud" ] || cloud="tests/fixtures/io/cube_quads.obj"
for f in "$server_bin" "$client_bin" "$model"; do
  [ -e "$f" ] || { echo "soak: $f is missing (run make build first)" >&2; exit 2; }
done
mkdir -p "$out"

free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status"; }

server_pid=""
cleanup() { [ -n "$server_pid" ] && kill -9 "$server_pid" 2>/dev/null || true; }
trap cleanup EXIT

# start_server QUEUE: starts gsh-server, waits for SERVING, sets server_pid and address.
start_server() {
  local port; port=$(free_port)
  address="127.0.0.1:$port"
  "$server_bin" --model "$model" --address "$address" --metrics-address "" --log-level warn \
    --queue "$1" >"$out/server.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 1 600); do
    "$client_bin" --address "$address" --timeout 2 health >/dev/null 2>&1 && return 0
    kill -0 "$server_pid" 2>/dev/null || { echo "soak: gsh-server died at start:"; cat "$out/server.log"; exit 1; }
    sleep 0.1
  done
  echo "soak: gsh-server not SERVING after 60 s" >&2; exit 1
}

stop_server() {
  kill -TERM "$server_pid"
  local code=0; wait "$server_pid" || code=$?
  server_pid=""
  [ "$code" -eq 0 ] || { echo "soak: gsh-server exited $code on SIGTERM" >&2; cat "$out/server.log"; exit 1; }
}

json() { /usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }

failed=0
echo "soak: cloud $cloud, model $model, $soak_seconds s at concurrency 32"
start_server 32
echo "soak: gsh-server pid $server_pid on $address (queue 32)"
"$client_bin" --address "$address" --timeout 300 --json bench --concurrency 32 --requests 0 \
  --duration "$soak_seconds" --allow-errors "$cloud" >"$out/soak.json" &
bench_pid=$!
: >"$out/rss.tsv"
start=$(date +%s)
while kill -0 "$bench_pid" 2>/dev/null; do
  echo -e "$(( $(date +%s) - start ))\t$(rss_kb "$server_pid")" >>"$out/rss.tsv"
  sleep 5
done
wait "$bench_pid" || { echo "soak: gsh-client bench failed" >&2; failed=1; }
echo -e "$(( $(date +%s) - start ))\t$(rss_kb "$server_pid")" >>"$out/rss.tsv"
stop_server

calls=$(json "$out/soak.json" 'd["calls"]'); errors=$(json "$out/soak.json" 'd["failed"]')
p50=$(json "$out/soak.json" 'd["latency_ms"]["p50"]'); p99=$(json "$out/soak.json" 'd["latency_ms"]["p99"]')
rps=$(json "$out/soak.json" 'round(d["throughput_rps"], 1)')
read -r rss_warm rss_end rss_max < <(awk -v w="$warmup_seconds" \
  '$1 >= w && !warm {warm=$2} $1 >= w && $2 > max {max=$2} {last=$2} END {print warm, last, max}' "$out/rss.tsv")
growth=$(awk -v a="$rss_warm" -v b="$rss_max" 'BEGIN {printf "%.1f", 100 * (b - a) / a}')
echo "soak: $calls calls, $errors errors, $rps req/s, p50 $p50 ms, p99 $p99 ms"
echo "soak: VmRSS after ${warmup_seconds} s warm-up $((rss_warm / 1024)) MiB, max after it $((rss_max / 1024)) MiB," \
     "at the end $((rss_end / 1024)) MiB: growth ${growth}% (limit 10%)"
[ "$errors" -eq 0 ] || { echo "soak: FAIL: $errors calls failed:"; json "$out/soak.json" 'd["errors"]'; failed=1; }
awk -v g="$growth" 'BEGIN {exit !(g < 10)}' || { echo "soak: FAIL: memory grew ${growth}%"; failed=1; }

echo "soak: overload, $overload_seconds s at concurrency 32 on the default queue"
start_server -1
"$client_bin" --address "$address" --timeout 300 --json bench --concurrency 32 --requests 0 \
  --duration "$overload_seconds" --allow-errors "$cloud" >"$out/overload.json" || failed=1
stop_server
codes=$(json "$out/overload.json" '",".join(sorted(d["errors"].keys()))')
ok=$(json "$out/overload.json" 'd["ok"]'); rejected=$(json "$out/overload.json" 'd["rejected"]')
echo "soak: overload: $ok ok, $rejected RESOURCE_EXHAUSTED, error codes seen: ${codes:-none}," \
     "p50 $(json "$out/overload.json" 'd["latency_ms"]["p50"]') ms (ok calls)"
[ -z "$codes" ] || [ "$codes" = "RESOURCE_EXHAUSTED" ] || { echo "soak: FAIL: unexpected codes $codes"; failed=1; }
[ "$ok" -gt 0 ] || { echo "soak: FAIL: no call succeeded under overload"; failed=1; }

{
  echo "calls=$calls errors=$errors rps=$rps p50_ms=$p50 p99_ms=$p99"
  echo "rss_warm_kb=$rss_warm rss_max_kb=$rss_max rss_end_kb=$rss_end growth_pct=$growth"
  echo "overload_ok=$ok overload_rejected=$rejected overload_codes=${codes:-none}"
} >"$out/summary.txt"
[ "$failed" -eq 0 ] && echo "soak: PASS" || echo "soak: FAIL"
exit "$failed"
