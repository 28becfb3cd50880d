#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer run of the whole test suite: builds every target
# with clang in the fuzz build directory (VIBFUSE_FUZZ=ON instruments every library with
# -fsanitize=fuzzer-no-link,address,undefined, cmake/VibfuseOptions.cmake), so tools/ci-fuzz.sh
# afterwards finds its targets built. UBSan does not recover: the first report fails its test.
# Left out: the CAN VM test (qemu TCG is slow enough without ASan; its C++ side runs in the CAN
# component tests), the fuzz corpus replays (ci-fuzz.sh runs them) and the integration tier
# (the real vibfused process against real peers, with wall-clock bounds such as "stops within
# 1 s" that a 2-3x slower sanitized build does not keep; it runs in the normal build). The
# in-process daemon tests (pipeline, reloads, delays) do run here. Called by tools/ci-extra.sh. Environment: FUZZ_BUILD_DIR (default build-fuzz), JOBS (default nproc).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${FUZZ_BUILD_DIR:-build-fuzz}
jobs=${JOBS:-$(nproc)}

cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DVIBFUSE_FUZZ=ON \
  -DVIBFUSE_BUILD_BENCH=OFF -DVIBFUSE_TEST_TIMEOUT_S=600 >"$build.configure.log" 2>&1 || { cat "$build.configure.log"; exit 1; }
cmake --build "$build" -j "$jobs"

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
export VIBFUSE_STRESS_SCALE="${VIBFUSE_STRESS_SCALE:-0.25}"
export VIBFUSE_TEST_WATCHDOG_S="${VIBFUSE_TEST_WATCHDOG_S:-300}"
ctest --test-dir "$build" -j "$jobs" --timeout 600 --output-on-failure -LE "^(vm|fuzz|integration)$"
echo "ci-asan: the suite passed under ASan + UBSan"
