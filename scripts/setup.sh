#!/usr/bin/env bash
# Installs every missing dependency of one profile from Debian's archive.
#   bash scripts/setup.sh [test]   build + test (default; what `make run` and `make test` use)
#   bash scripts/setup.sh build    what compiling gsh-server, gsh-client, gsh-train needs (image build)
#   bash scripts/setup.sh fuzz     test + clang-19 with libFuzzer (`make fuzz`)
#   bash scripts/setup.sh image    test + podman, debootstrap, nginx (docker/test-image.sh)
# The test profiles also install buf (@bufbuild/buf, from the npm registry) for the reflection
# e2e test. Idempotent: prints nothing and touches nothing when all is present.
set -euo pipefail

profile="${1:-test}"
build=(
  build-essential cmake ninja-build pkg-config git
  libpcl-dev libeigen3-dev
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc grpc-proto
  libsvm-dev libspdlog-dev libcli11-dev prometheus-cpp-dev
)
test=(
  "${build[@]}"
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-grpcio python3-protobuf python3-yaml openssl
)
case "$profile" in
  build) packages=("${build[@]}") ;;
  test)  packages=("${test[@]}") ;;
  fuzz)  packages=("${test[@]}" clang-19 libclang-rt-19-dev llvm-19) ;;
  image) packages=("${test[@]}" podman debootstrap nginx-light) ;;
  *) echo "setup: unknown profile '$profile' (build, test, fuzz or image)" >&2; exit 2 ;;
esac

# buf for the e2e reflection test: from npm (Debian has no package), pinned.
install_buf() {
  [ "$profile" = build ] && return 0
  command -v buf >/dev/null && return 0
  command -v npm >/dev/null || return 0  # installed below with the Debian packages when missing
  echo "setup: installing buf (npm @bufbuild/buf@1.76.0)"
  local sudo_npm=""
  [ "$(id -u)" -ne 0 ] && sudo_npm="sudo"
  $sudo_npm npm install -g --silent @bufbuild/buf@1.76.0 >/dev/null 2>&1 ||
    echo "setup: could not install buf from npm; the buf reflection e2e test will not be registered" >&2
}

if [ "$profile" != build ] && ! command -v npm >/dev/null; then
  packages+=(npm)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  install_buf
  exit 0
fi

echo "setup: installing ${missing[*]}"
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "setup: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
# Wait for another apt/dpkg run to finish rather than fail on its lock.
lock=(-o DPkg::Lock::Timeout=600)
$sudo apt-get "${lock[@]}" update -qq
$sudo apt-get "${lock[@]}" install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
install_buf
echo "setup: done"
