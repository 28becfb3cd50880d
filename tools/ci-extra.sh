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

step "clang-format" tools/check-format.sh
[ -x tools/ci-tsan.sh ] && step "thread sanitizer" tools/ci-tsan.sh
# ASan+UBSan first: it builds the fuzz build directory whole, so fuzzing only runs its targets.
[ -x tools/ci-asan.sh ] && step "address + undefined-behaviour sanitizers" tools/ci-asan.sh
[ -x tools/ci-fuzz.sh ] && step "fuzzing" tools/ci-fuzz.sh
[ -x tools/ci-container.sh ] && step "container image" tools/ci-container.sh
# arm64: the sysroot, the cross build, the .deb in an arm64 root, the unit and component tests
# under qemu-user (docs/arm64.md); budgeted at 12 minutes (about 16 today, bench/RESULTS.md).
# Bounded at 30 against a hang, not at the budget: a slow but working step must not fail CI.
[ -x tools/ci-arm64.sh ] && step "arm64 cross build" timeout --kill-after=10 1800 tools/ci-arm64.sh
exit 0
