#!/usr/bin/env bash
# Installs the Debian 12 packages vibfuse needs to build, run and test. Idempotent: it only calls
# apt-get when something is missing, so `make run` / `make test` stay fast on a prepared machine.
# Usage: tools/install-deps.sh [build|test]   (test also installs the independent test peers)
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
[ "${1:-build}" = test ] && want+=("${test_pkgs[@]}")

missing=()
for p in "${want[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
