#!/usr/bin/env bash
# The arm64 CI step (docs/arm64.md): the arm64 Debian root, the cross build (libraries, vibfused,
# the unit and component test binaries; no bench, fuzz or CAN VM), the arm64 .deb, the unit and
# component tests under qemu-user, and the package installed into the arm64 root where
# `vibfused --check-config` runs on the shipped configuration. Each stage is bounded and timed.
# Budget: 12 minutes on the 2-core CI machine. From nothing cached not met: about 16 minutes
# estimated for a quiet machine, most of it the compile (bench/RESULTS.md, "arm64 cross build").
# A machine that keeps VIBFUSE_CACHE_DIR (the arm64 root's tarball, tools/arm64-sysroot.sh) and
# the ccache directory (the cross objects, Makefile) skips mmdebstrap and recompiles only what
# changed. The stage bounds are against hangs, with room above the estimates for a loaded machine.
# Usage: tools/ci-arm64.sh      (as root; BUILD_DIR, VIBFUSE_ARM64_SYSROOT, JOBS override)
set -euo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)
build=${BUILD_DIR:-build-arm64}
sysroot=${VIBFUSE_ARM64_SYSROOT:-$src/build-arm64-sysroot}
jobs=${JOBS:-$(nproc)}
export VIBFUSE_ARM64_SYSROOT=$sysroot

stage() {
  local name=$1 limit=$2
  shift 2
  local t0
  t0=$(date +%s)
  echo "ci-arm64: $name (at most $limit s)"
  timeout --kill-after=10 "$limit" "$@"
  echo "ci-arm64: $name done in $(($(date +%s) - t0)) s"
}

# The package's Depends against what the arm64 binary really needs: every NEEDED shared library of
# the packaged vibfused must belong (in the arm64 root's dpkg database) to a package it names.
check_depends() {
  local deb=$1 tmp depends lib path pkg bad=0
  tmp=$(mktemp -d)
  dpkg-deb -x "$deb" "$tmp"
  # One package name a line: "a (>= 1), b | c" -> a, b, c.
  depends=$(dpkg-deb -f "$deb" Depends | tr ',|' '\n\n' | sed 's/^ *//; s/[ (].*//')
  for lib in $(aarch64-linux-gnu-readelf -d "$tmp/usr/bin/vibfused" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p'); do
    path=$(cd "$sysroot" && find usr/lib/aarch64-linux-gnu -maxdepth 1 -name "$lib" | head -1)
    # Merged /usr: dpkg knows some libraries (libc6's) by their /lib path.
    pkg=""
    if [ -n "$path" ]; then
      pkg=$( (dpkg-query --admindir="$sysroot/var/lib/dpkg" -S "/$path" ||
        dpkg-query --admindir="$sysroot/var/lib/dpkg" -S "/${path#usr/}") 2>/dev/null |
        cut -d: -f1 | head -1 || true)
    fi
    if [ -z "$path" ] || [ -z "$pkg" ]; then
      echo "ci-arm64: $lib (NEEDED by vibfused) is in no package of the arm64 root" >&2
      bad=1
    elif ! grep -qxF "$pkg" <<<"$depends"; then
      echo "ci-arm64: $lib comes from $pkg, which the package's Depends does not name" >&2
      bad=1
    else
      echo "ci-arm64:   $lib <- $pkg"
    fi
  done
  rm -rf "$tmp"
  return $bad
}

# Installs the .deb into the arm64 root with the root's own (arm64) dpkg, under qemu-user through
# binfmt_misc, runs the installed daemon's config check, and removes the package again so the
# root stays the pristine sysroot of the next build.
check_in_root() {
  local deb=$1 arch
  arch=$(dpkg-deb -f "$deb" Architecture)
  [ "$arch" = arm64 ] || { echo "ci-arm64: $deb has Architecture $arch" >&2; return 1; }
  check_depends "$deb"
  cp "$deb" "$sysroot/tmp/vibfuse.deb"
  chroot "$sysroot" dpkg -i /tmp/vibfuse.deb
  chroot "$sysroot" /usr/bin/vibfused --version
  chroot "$sysroot" /usr/bin/vibfused --check-config /etc/vibfuse/vibfused.yaml
  chroot "$sysroot" dpkg --purge vibfuse
  rm -f "$sysroot/tmp/vibfuse.deb"
}

# timeout runs programs, not shell functions: the package check is this script again.
if [ "${1:-}" = --check-deb ]; then
  check_in_root "$2"
  exit 0
fi

stage "arm64 root (tools/install-deps.sh arm64)" 420 tools/install-deps.sh arm64
stage "cross build" 1200 make build ARCH=arm64 BUILD_DIR="$build" JOBS="$jobs"
stage "arm64 .deb" 120 make package ARCH=arm64 BUILD_DIR="$build" JOBS="$jobs"
deb=$(ls -t "$build"/vibfuse_*_arm64.deb | head -1)
stage "package in the arm64 root" 120 "$0" --check-deb "$deb"
# Not under qemu: LongRun.ThirtyDaysJointStaysHealthy, a 30-day simulated run of the joint
# filter (3 s natively) that exceeds the fusion tests' 120 s watchdog under emulation (docs/arm64.md).
stage "unit and component tests under qemu-user" 600 \
  ctest --test-dir "$build" --output-on-failure -j "$jobs" --timeout 300 \
  -E '^LongRun\.ThirtyDaysJointStaysHealthy$'
