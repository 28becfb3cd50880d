#!/usr/bin/env bash
# Installs the Debian 12 packages vibfuse needs to build, run and test. Idempotent: it only calls
# apt-get when something is missing, so `make run` / `make test` stay fast on a prepared machine.
# Usage: tools/install-deps.sh [build|test|arm64]...   (test also installs the independent test
#        peers; arm64 also makes the arm64 Debian root of the cross build, tools/arm64-sysroot.sh,
#        at $VIBFUSE_ARM64_SYSROOT, default build-arm64-sysroot/ in the source tree)
set -euo pipefail

build_pkgs=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libboost-dev libboost-system-dev libmodbus-dev libspdlog-dev libfmt-dev
  libyaml-cpp-dev prometheus-cpp-dev nlohmann-json3-dev libssl-dev libgtest-dev libgmock-dev libbenchmark-dev libsystemd-dev
  libmosquitto-dev libcli11-dev
)
test_pkgs=(
  clang libclang-rt-14-dev python3 python3-pymodbus python3-serial python3-serial-asyncio python3-can socat prometheus mbpoll docker-compose python3-yaml
  curl sox qemu-system-x86 busybox-static kmod cpio xz-utils can-utils systemd
  chromium chromium-driver python3-selenium openssl
  mosquitto python3-paho-mqtt
)

want=("${build_pkgs[@]}")
arm64=no
for mode in "${@:-build}"; do
  case $mode in
    build) ;;
    test) want+=("${test_pkgs[@]}") ;;
    arm64) arm64=yes ;;
    *) echo "install-deps: unknown mode $mode (build, test, arm64)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${want[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
if [ ${#missing[@]} -ne 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
if [ $arm64 = yes ]; then
  src=$(cd "$(dirname "$0")/.." && pwd)
  $SUDO "$src/tools/arm64-sysroot.sh" "${VIBFUSE_ARM64_SYSROOT:-$src/build-arm64-sysroot}"
fi
