#!/usr/bin/env bash
# A foreign gRPC client that knows nothing but what server reflection tells it: buf curl
# (@bufbuild/buf from npm) lists every method of a real gsh-server and calls one method of each
# service through reflection alone (grpcurl works the same way).
# usage: buf_reflection_test.sh SERVER_BIN MODEL BUF_BIN
set -euo pipefail
server="$1" model="$2" buf="$3"
log="$(mktemp)"
port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$server" --model "$model" --address "127.0.0.1:$port" --workers 1 >"$log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; rm -f "$log"' EXIT
url="http://127.0.0.1:$port"
curl_args=(--protocol grpc --http2-prior-knowledge --timeout 60s)
for _ in $(seq 1 600); do  # a hang guard only: sanitizer builds start slowly
  "$buf" curl "${curl_args[@]}" "$url/grpc.health.v1.Health/Check" >/dev/null 2>&1 && break
  kill -0 "$pid" 2>/dev/null || { cat "$log"; echo "buf test: the server exited" >&2; exit 1; }
  sleep 0.5
done

fail() { echo "buf test: $*" >&2; exit 1; }
methods="$("$buf" curl "${curl_args[@]}" --list-methods "$url")" || fail "--list-methods failed"
for m in grpc.health.v1.Health/Check grpc.health.v1.Health/Watch \
         grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo \
         gsh.v1.Classifier/ClassifyCloud gsh.v1.Classifier/ClassifyStream \
         gsh.v1.Classifier/ComputeDescriptor gsh.v1.Classifier/GetModelInfo; do
  grep -qx "$m" <<<"$methods" || fail "--list-methods lacks $m: $methods"
done
health="$("$buf" curl "${curl_args[@]}" -d '{"service": "gsh.v1.Classifier"}' "$url/grpc.health.v1.Health/Check")" ||
  fail "Health/Check through reflection failed"
grep -q '"status": "SERVING"' <<<"$health" || fail "Health/Check: $health"
info="$("$buf" curl "${curl_args[@]}" "$url/gsh.v1.Classifier/GetModelInfo")" || fail "GetModelInfo failed"
grep -q '"classes"' <<<"$info" || fail "GetModelInfo: $info"
# A malformed request through reflection: INVALID_ARGUMENT with the reason.
if bad="$("$buf" curl "${curl_args[@]}" -d '{"cloud": {"xyz": [0, 0]}}' "$url/gsh.v1.Classifier/ClassifyCloud" 2>&1)"; then
  fail "a 2-value cloud was accepted: $bad"
fi
grep -qi "invalid_argument" <<<"$bad" || fail "expected INVALID_ARGUMENT: $bad"
grep -q "not a multiple of 3" <<<"$bad" || fail "the message does not say what was wrong: $bad"
echo "buf test: ok ($(wc -l <<<"$methods") methods listed and called through reflection)"
