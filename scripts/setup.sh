#!/usr/bin/env bash
# Installs every missing dependency of one profile from Debian's archive.
#   bash scripts/setup.sh [test]   build + test (default; what `make run` and `make test` use)
#   bash scripts/setup.sh build    what compiling gsh-server, gsh-client, gsh-train needs (image build)
#   bash scripts/setup.sh fuzz     test + clang-19 with libFuzzer (`make fuzz`)
#   bash scripts/setup.sh image    test + podman, debootstrap, nginx (docker/test-image.sh)
# Idempotent: prints nothing and touches nothing when all is present.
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
  python3 python3-grpcio python3-protobuf openssl
)
case "$profile" in
  build) packages=("${build[@]}") ;;
  test)  packages=("${test[@]}") ;;
  fuzz)  packages=("${test[@]}" clang-19 libclang-rt-19-dev llvm-19) ;;
  image) packages=("${test[@]}" podman debootstrap nginx-light) ;;
  *) echo "setup: unknown profile '$profile' (build, test, fuzz or image)" >&2; exit 2 ;;
esac

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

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
echo "setup: done"
