#!/usr/bin/env bash
# Builds docker/Dockerfile with podman and smoke-tests the image, with no container engine running
# (`make image` runs this after `scripts/setup.sh image`; needs root: podman, chroot, unshare).
#   1. base images: debian:bookworm and debian:bookworm-slim, made with debootstrap when podman
#      does not have them (no registry is reachable here); the trees are cached
#   2. podman build --isolation=chroot --format docker
#   3. smoke test in a chroot of the image's filesystem (podman mount), in a private network
#      namespace: the image's own entrypoint and environment, its HEALTHCHECK command, a
#      classification over loopback, SIGTERM -> exit 0; no compiler, no -dev package, non-root
#   4. the balancer: nginx -t on docker/nginx/nginx.conf, then that config in front of two of the
#      image's servers (calls reach both; one stopping loses none); nothing written outside /tmp
#   5. YAML syntax of compose*.yaml and k8s/*.yaml
# Each phase's time is printed at the end; any failure exits non-zero with "test-image: FAIL".
# Environment: GSH_IMAGE (tag, gsh:dev), GSH_IMAGE_CACHE (debootstrap trees),
# DEBIAN_MIRROR (http://deb.debian.org/debian).
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
image=${GSH_IMAGE:-gsh:dev}
cache=${GSH_IMAGE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/gsh-image}
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
base=docker.io/library/debian
default_path=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin

fail() { echo "test-image: FAIL: $*" >&2; exit 1; }
for tool in podman debootstrap nginx chroot unshare ip python3; do
  command -v "$tool" >/dev/null || fail "$tool missing (bash scripts/setup.sh image installs it)"
done
[ "$(id -u)" -eq 0 ] || fail "needs root (podman storage, chroot, mounts)"

timings=()
phase_start=$SECONDS
phase() {  # phase NAME: closes the previous phase's timer
  [ -n "${phase_name:-}" ] && timings+=("$(printf '%-12s %4ds' "$phase_name" $((SECONDS - phase_start)))")
  phase_name=$1 phase_start=$SECONDS
  echo "== $1"
}

# --- cleanup: whatever the smoke test set up, in reverse ---------------------------------------
container="" root="" tmp=$(mktemp -d)
cleanup() {
  set +e
  if [ -n "$root" ]; then
    for p in /proc/[0-9]*; do  # anything still running inside the image (a failed test)
      [ "$(readlink "$p/root" 2>/dev/null)" = "$root" ] && kill -KILL "${p#/proc/}" 2>/dev/null
    done
    for m in "$root/etc/hosts" "$root/dev" "$root/proc"; do
      mountpoint -q "$m" 2>/dev/null && umount -l "$m"
    done
  fi
  [ -n "$container" ] && { podman umount "$container" >/dev/null 2>&1 || true
                           podman rm -f "$container" >/dev/null 2>&1 || true; }
  rm -rf "$tmp"
}
trap cleanup EXIT

# --- 1. base images ------------------------------------------------------------------------------
# What the official images are, approximately: a debootstrap minbase with the image's apt sources
# (bookworm, -updates, -security, as deb822) and apt settings; slim also drops docs, man pages and
# locales and keeps dpkg from installing them.
write_apt_config() {  # ROOTFS
  rm -f "$1/etc/apt/sources.list"
  cat > "$1/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: ${mirror}
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: ${mirror}-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  cat > "$1/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache ""; Dir::Cache::srcpkgcache "";
EOF
  echo 'Acquire::Languages "none";' > "$1/etc/apt/apt.conf.d/docker-no-languages"
  echo 'force-unsafe-io' > "$1/etc/dpkg/dpkg.cfg.d/docker-apt-speedup"
  rm -rf "$1"/var/lib/apt/lists/* "$1"/var/cache/apt/* "$1"/var/log/* "$1"/tmp/* "$1"/root/.bash_history
  : > "$1/etc/hostname"; rm -f "$1/etc/resolv.conf" "$1/etc/hosts"  # the runtime provides these
}

slim_down() {  # ROOTFS
  cat > "$1/etc/dpkg/dpkg.cfg.d/docker" <<'EOF'
# The "slim" variant: files normally unneeded in containers are excluded, and stay so.
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/lintian/overrides/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
path-exclude /usr/share/man/*
EOF
  find "$1/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
  find "$1/usr/share/doc" -mindepth 1 -type d -empty -delete
  rm -rf "$1"/usr/share/{groff,info,linda,lintian/overrides,man}/*
  find "$1/usr/share/locale" -mindepth 1 -maxdepth 1 -not -name locale.alias -exec rm -rf {} +
}

make_base_images() {
  local tree=$cache/bookworm slim=$cache/bookworm-slim
  if [ ! -f "$cache/bookworm.done" ]; then
    echo "debootstrap --variant=minbase bookworm into $tree (once; cached)"
    rm -rf "$tree" "$slim" "$cache/bookworm-slim.done" && mkdir -p "$cache"
    debootstrap --variant=minbase bookworm "$tree" "$mirror" > "$cache/debootstrap.log" 2>&1 \
      || { tail -20 "$cache/debootstrap.log" >&2; fail "debootstrap (log: $cache/debootstrap.log)"; }
    write_apt_config "$tree"
    touch "$cache/bookworm.done"
  fi
  if [ ! -f "$cache/bookworm-slim.done" ]; then
    rm -rf "$slim" && cp -a "$tree" "$slim" && slim_down "$slim" && touch "$cache/bookworm-slim.done"
  fi
  local tag dir
  for tag in bookworm bookworm-slim; do
    podman image exists "$base:$tag" && { echo "$base:$tag present"; continue; }
    dir=$cache/$tag
    echo "podman import $dir as $base:$tag"
    tar -C "$dir" --numeric-owner -c . \
      | podman import --change "ENV PATH=$default_path" --change 'CMD ["bash"]' - "$base:$tag" >/dev/null \
      || fail "podman import $base:$tag"
  done
}

phase "base images"
make_base_images

# --- 2. build ------------------------------------------------------------------------------------
phase "build"
# --pull=never: the bases are local; --format docker: OCI images cannot carry HEALTHCHECK.
podman build --isolation=chroot --pull=never --format docker -f "$repo/docker/Dockerfile" \
  -t "$image" "$repo" || fail "podman build"

# --- 3. the image's filesystem -------------------------------------------------------------------
phase "smoke test"
inspect() { podman image inspect --format "$1" "$image"; }
inspect_list() { inspect "{{range $1}}{{println .}}{{end}}" | sed '/^$/d'; }
user=$(inspect '{{.Config.User}}')
case "${user%%:*}" in ""|0|root) fail "image runs as root (User='$user')" ;; esac
mapfile -t entrypoint < <(inspect_list .Config.Entrypoint)
mapfile -t env < <(inspect_list .Config.Env)
mapfile -t healthcheck < <(inspect_list .HealthCheck.Test)
[ "${healthcheck[0]:-}" = CMD ] || fail "no exec-form HEALTHCHECK in the image (got '${healthcheck[*]}')"
healthcheck=("${healthcheck[@]:1}")
echo "user $user; entrypoint ${entrypoint[*]}; healthcheck ${healthcheck[*]}"
printf '  env %s\n' "${env[@]}"

container=$(podman create "$image")
root=$(podman mount "$container")
# What a runtime provides: /proc, a minimal /dev, /etc/hosts. The fixtures go to the container's
# own layer, which podman rm discards.
mount -t proc proc "$root/proc"
mount -t tmpfs -o mode=755,size=1m tmpfs "$root/dev"
for node in "null 1 3" "zero 1 5" "random 1 8" "urandom 1 9"; do
  read -r name major minor <<< "$node"; mknod -m 666 "$root/dev/$name" c "$major" "$minor"
done
printf '127.0.0.1\tlocalhost\n::1\tlocalhost ip6-localhost\n' > "$tmp/hosts"
touch "$root/etc/hosts" && mount --bind "$tmp/hosts" "$root/etc/hosts"
mkdir -p "$root/tmp/fixtures"
cp "$repo/tests/fixtures/io/normals_binary.pcd" "$repo/tests/fixtures/io/cube.off" "$root/tmp/fixtures/"

for c in gcc cc c++ g++ clang cpp; do
  found=$(chroot "$root" /bin/sh -c "command -v $c" || true)
  [ -z "$found" ] || fail "compiler in the image: $found"
done
dev_packages=$(chroot "$root" dpkg-query -W -f '${Package}\n' | grep -E -- '-dev(:|$)' || true)
[ -z "$dev_packages" ] || fail "-dev packages in the image: $(echo $dev_packages)"
echo "no compiler, no -dev package ($(chroot "$root" dpkg-query -W -f '.\n' | wc -l) packages)"

# These run in a fresh network namespace (loopback only): the image's own listen addresses
# (0.0.0.0:50051 and :9464) cannot clash with anything on this host.
# An array, not a function: `cmd &` then makes $! the server itself, not a subshell.
in_image=(chroot --userspec="$user" "$root" /usr/bin/env -i "${env[@]}")
wait_healthy() {  # PID COMMAND...: until COMMAND (in the image) succeeds, 60 s at most
  local pid=$1 i; shift
  for i in $(seq 1 60); do
    "${in_image[@]}" "$@" > "$tmp/health.txt" 2>&1 && return 0
    kill -0 "$pid" 2>/dev/null || { echo "exited before it was healthy"; return 1; }
    sleep 1
  done
  echo "not healthy after 60 s: $(cat "$tmp/health.txt")"; return 1
}
in_netns() {  # FUNCTION: runs it in a new network namespace with this script's state
  unshare --net -- bash -c "set -euo pipefail; $(declare -p in_image entrypoint healthcheck tmp)
    $(declare -f wait_healthy "$1"); ip link set lo up; $1"
}

serve_one() {  # the image's entrypoint and environment, as a runtime starts it
  "${in_image[@]}" "${entrypoint[@]}" > "$tmp/server.log" 2>&1 &
  server=$!
  trap 'kill -KILL "$server" 2>/dev/null || true' EXIT
  wait_healthy "$server" "${healthcheck[@]}" || { cat "$tmp/server.log"; return 1; }
  echo "HEALTHCHECK passes: ${healthcheck[*]}"
  "${in_image[@]}" gsh-client --address localhost:50051 info > "$tmp/info.txt"
  "${in_image[@]}" gsh-client --address localhost:50051 --json classify \
    /tmp/fixtures/normals_binary.pcd /tmp/fixtures/cube.off > "$tmp/classify.json"
  kill -TERM "$server"
  local rc=0; wait "$server" || rc=$?
  [ "$rc" = 0 ] || { cat "$tmp/server.log"; echo "gsh-server exit status $rc after SIGTERM"; return 1; }
  echo "SIGTERM: exit status 0"
}
in_netns serve_one || fail "the image's server (log above)"
python3 - "$tmp/info.txt" "$tmp/classify.json" <<'EOF' || fail "classification output"
import json, re, sys
info = open(sys.argv[1]).read()
classes = [c.strip() for c in re.search(r"^classes\s+\d+:\s*(.*)$", info, re.M).group(1).split(",")]
for r in json.load(open(sys.argv[2])):
    label = r["labels"][0]["label"] if r.get("ok") and r.get("labels") else None
    if label not in classes:
        sys.exit(f"{r['file']}: no class in the answer: {r}")
    print(f"classified {r['file']}: {label} {r['labels'][0]['score']:.3f} ({r['round_trip_ms']:.1f} ms)")
EOF
grep -q '"level"' "$tmp/server.log" || fail "server log is not JSON: $(head -3 "$tmp/server.log")"
size=$(inspect '{{.Size}}')
echo "image $image: $(((size + 500000) / 1000000)) MB ($size bytes)"

# --- 4. the balancer: docker/nginx/nginx.conf in front of two of the image's servers ------------
phase "balancer"
# The compose service name 'gsh' does not resolve here: a copy names two loopback replicas.
sed 's/^\( *\)server gsh:50051\(.*\)$/\1server 127.0.0.1:50061\2\n\1server 127.0.0.1:50062\2/' \
  "$repo/docker/nginx/nginx.conf" > "$tmp/nginx.conf"
[ "$(grep -c 'server 127.0.0.1:5006' "$tmp/nginx.conf")" = 2 ] || fail "nginx.conf: no 'server gsh:50051' line"
nginx -t -q -p "$tmp" -c "$tmp/nginx.conf" || fail "nginx -t docker/nginx/nginx.conf"
echo "nginx -t: ok ($(nginx -v 2>&1))"

serve_balanced() {  # one address for two replicas; one replica stopping loses no call
  local replica port lb
  pids=()
  trap 'kill -KILL ${pids[*]} 2>/dev/null || true' EXIT
  for port in 50061 50062; do
    "${in_image[@]}" GSH_ADDRESS=127.0.0.1:$port GSH_METRICS_ADDRESS=off "${entrypoint[@]}" \
      > "$tmp/replica-$port.log" 2>&1 &
    pids+=($!)
  done
  nginx -p "$tmp" -c "$tmp/nginx.conf" -g "daemon off; pid $tmp/nginx.pid;" \
    > "$tmp/access.log" 2> "$tmp/nginx-error.log" &
  lb=$! && pids+=("$lb")
  wait_healthy "${pids[0]}" gsh-client --address 127.0.0.1:50061 health
  wait_healthy "${pids[1]}" gsh-client --address 127.0.0.1:50062 health
  wait_healthy "$lb" gsh-client --address localhost:50051 health
  local cube=/tmp/fixtures/cube.off
  "${in_image[@]}" gsh-client --address localhost:50051 classify $cube $cube $cube $cube > /dev/null
  for port in 50061 50062; do
    grep -q "ClassifyCloud.*grpc-status=0 upstream=127.0.0.1:$port" "$tmp/access.log" \
      || { echo "no call reached 127.0.0.1:$port:"; cat "$tmp/access.log"; return 1; }
  done
  echo "balanced: $(grep -c ClassifyCloud "$tmp/access.log") calls over both replicas"
  kill -TERM "${pids[1]}" && wait "${pids[1]}"
  "${in_image[@]}" gsh-client --address localhost:50051 classify $cube $cube $cube $cube > /dev/null \
    || { echo "calls lost with one replica stopped:"; cat "$tmp/access.log" "$tmp/nginx-error.log"; return 1; }
  echo "one replica stopped: 4 of 4 calls answered by the other"
  kill -QUIT "$lb" && wait "$lb"
  kill -TERM "${pids[0]}" && wait "${pids[0]}"
}
in_netns serve_balanced || fail "balancer"
# readOnlyRootFilesystem (k8s/deployment.yaml) holds only if nothing outside /tmp was written.
written=$(podman diff "$container" | grep -vE '^(A|C) /tmp(/|$)|^C /etc$|^A /etc/hosts$' || true)
[ -z "$written" ] || fail "servers or clients wrote to the image's filesystem: $(echo $written)"
echo "nothing written outside /tmp"

# --- 5. manifests --------------------------------------------------------------------------------
phase "manifests"
if /usr/bin/python3 -c 'import yaml' 2>/dev/null; then
  /usr/bin/python3 - "$repo"/docker/compose*.yaml "$repo"/docker/k8s/*.yaml "$repo"/docker/k8s/training/*.yaml <<'EOF' || fail "YAML"
import sys, yaml
for path in sys.argv[1:]:
    docs = [d for d in yaml.safe_load_all(open(path)) if d is not None]
    kinds = [d.get("kind", "compose file") for d in docs]
    print(f"yaml ok: {path.split('/docker/')[-1]}: {', '.join(kinds)}")
EOF
else
  echo "YAML not checked: /usr/bin/python3 has no yaml module (apt-get install python3-yaml)"
fi

phase "done"
printf '  %s\n' "${timings[@]}"
echo "test-image: PASS ($image, $(((size + 500000) / 1000000)) MB, ${SECONDS}s)"
