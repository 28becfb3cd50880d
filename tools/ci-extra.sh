#!/usr/bin/env bash
# The CI checks that need builds of their own, after `make test`: ThreadSanitizer on the
# concurrent code, the whole suite under ASan + UBSan, bounded libFuzzer runs with corpus replay,
# clang-format conformance, the container image, the arm64 cross build under qemu-user.
# Each step is a script of its own so a developer can run one alone.
set -euo pipefail
cd "$(dirname "$0")/.."

step() {
  local name=$1
  shift
  local t0
  t0=$(date +%s)
  echo "ci-extra: $name"
  "$@"
  echo "ci-extra: $name passed in $(( $(date +%s) - t0 )) s"
}

# The arm64 root (tools/arm64-sysroot.sh: host packages, then mmdebstrap, mostly download and
# unpack, little CPU) is made in the background from the start, so its minutes overlap the
# sanitizer builds instead of adding to the run; it is waited for before the next step that uses
# apt (the container's podman) and the arm64 step finds it done. Bounded against a hang.
arm64_root_pid=""
if [ -x tools/ci-arm64.sh ]; then
  timeout --kill-after=10 1200 tools/install-deps.sh arm64 >build-arm64-root.log 2>&1 &
  arm64_root_pid=$!
fi
wait_arm64_root() {
  [ -n "$arm64_root_pid" ] || return 0
  wait "$arm64_root_pid" || { tail -n 40 build-arm64-root.log; echo "ci-extra: arm64 root failed"; return 1; }
  arm64_root_pid=""
}

step "clang-format" tools/check-format.sh
[ -x tools/ci-tsan.sh ] && step "thread sanitizer" tools/ci-tsan.sh
# ASan+UBSan first: it builds the fuzz build directory whole, so fuzzing only runs its targets.
[ -x tools/ci-asan.sh ] && step "address + undefined-behaviour sanitizers" tools/ci-asan.sh
[ -x tools/ci-fuzz.sh ] && step "fuzzing" tools/ci-fuzz.sh
step "arm64 root, made in the background (tools/install-deps.sh arm64)" wait_arm64_root
[ -x tools/ci-container.sh ] && step "container image" tools/ci-container.sh
# arm64: the sysroot, the cross build, the .deb in an arm64 root, the unit and component tests
# under qemu-user (docs/arm64.md); budgeted at 12 minutes (about 16 today, bench/RESULTS.md).
# Bounded at 30 against a hang, not at the budget: a slow but working step must not fail CI.
[ -x tools/ci-arm64.sh ] && step "arm64 cross build" timeout --kill-after=10 1800 tools/ci-arm64.sh
exit 0
