#!/usr/bin/env bash
# Builds an arm64 Debian 12 root that serves two purposes for the arm64 cross build
# (docs/arm64.md): the sysroot the cross compiler links against, and the arm64 system the
# built .deb is installed into and run in (under qemu-user) as a check.
# Why a separate root and not `apt-get install libfoo-dev:arm64` beside the amd64 packages:
# libyaml-cpp-dev (and a few others) are not Multi-Arch: same, so their amd64 and arm64 -dev
# packages cannot be co-installed on the build machine.
# Usage: tools/arm64-sysroot.sh DIR      (run as root; about 4 minutes from nothing; a second
#        run finds DIR complete and returns at once)
# Also installs the cross toolchain, ccache (the cross build uses it, Makefile) and
# qemu-user-static and registers qemu-aarch64 with binfmt_misc, so arm64 programs (tests, the
# chroot's dpkg) run transparently here.
set -euo pipefail
dir=${1:?usage: arm64-sysroot.sh DIR}
export DEBIAN_FRONTEND=noninteractive

# arch-test is only a Recommends of mmdebstrap, which --no-install-recommends leaves out, yet
# mmdebstrap needs it for a foreign architecture (a fresh machine failed with "install arch-test
# for foreign architecture support"); gpg and libdpkg-perl, its other Recommends that root mode
# can use, come too, so the next one missing does not fail CI.
host_pkgs=(mmdebstrap arch-test gpg libdpkg-perl g++-aarch64-linux-gnu qemu-user-static
  binfmt-support ccache)
missing=()
for p in "${host_pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -ne 0 ]; then
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# binfmt_misc: the kernel hands arm64 ELF files to qemu-aarch64-static. The F (fix binary) flag
# that Debian's registration sets lets it work inside the chroot too, where the interpreter
# path does not exist.
[ -e /proc/sys/fs/binfmt_misc/register ] || mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc
update-binfmts --enable qemu-aarch64 >/dev/null 2>&1 || true

# The -dev packages of cmake/VibfuseDeps.cmake and the optional MQTT publisher (their runtime
# libraries come with them, which the .deb check needs), plus the test libraries. Not
# libbenchmark-dev: bench is not cross built.
pkgs=(
  libeigen3-dev libboost-dev libyaml-cpp-dev libspdlog-dev libfmt-dev prometheus-cpp-dev
  nlohmann-json3-dev libssl-dev libmodbus-dev libsystemd-dev libmosquitto-dev libcli11-dev
  libgtest-dev libgmock-dev
)
# The stamp is written last, so an interrupted run is redone rather than taken as complete; it
# holds the package list, so a root made before a package was added is made again.
stamp="$dir/.vibfuse-sysroot-complete"
if [ -e "$stamp" ] && [ "$(cat "$stamp")" = "${pkgs[*]}" ]; then
  echo "arm64-sysroot: $dir already complete"
  exit 0
fi
rm -rf "$dir"

# The same suites as a Debian 12 build machine (point release and security updates), so the
# arm64 libraries have the versions the amd64 ones have.
suites=(
  "deb http://deb.debian.org/debian bookworm main"
  "deb http://deb.debian.org/debian bookworm-updates main"
  "deb http://deb.debian.org/debian-security bookworm-security main"
)
# A finished root is also kept as a tarball in VIBFUSE_CACHE_DIR (default /var/cache/vibfuse;
# empty: no cache), keyed on what decides its contents: the package list, the suites and the
# month (so the security updates it carries are at most a month old). A machine that kept it
# unpacks the root in seconds instead of running mmdebstrap (about 4 minutes, bench/RESULTS.md).
cache_dir=${VIBFUSE_CACHE_DIR-/var/cache/vibfuse}
key=$(printf '%s\n' "${pkgs[@]}" "${suites[@]}" "$(date -u +%Y-%m)" | sha256sum | cut -c1-16)
tarball=${cache_dir:+$cache_dir/arm64-sysroot-$key.tar}
if [ -n "$tarball" ] && [ -f "$tarball" ]; then
  mkdir -p "$dir"
  tar -C "$dir" --numeric-owner -xpf "$tarball"
  echo "${pkgs[*]}" >"$stamp"
  echo "arm64-sysroot: ready at $dir (from $tarball)"
  exit 0
fi

include=$(IFS=,; echo "${pkgs[*]}")
mmdebstrap --architectures=arm64 --variant=minbase --include="$include" bookworm "$dir" \
  "${suites[@]}"
if [ -n "$tarball" ]; then
  # Written aside and renamed: an interrupted copy is never taken for a root. Older keys go.
  mkdir -p "$cache_dir"
  rm -f "$cache_dir"/arm64-sysroot-*.tar
  tar -C "$dir" --numeric-owner -cpf "$tarball.part" . && mv "$tarball.part" "$tarball"
fi
echo "${pkgs[*]}" >"$stamp"
echo "arm64-sysroot: ready at $dir"
