#!/usr/bin/env bash
# ThreadSanitizer run of the concurrent acquisition code: the SPSC stream transport stress test,
# the plugin host (restart/backoff/stop) and the simulated plugin under its host; and the shared
# sample history (outputs/history.hpp: one writer, readers racing it through its seqlock). Uses a
# build directory of its own so the normal build is untouched. Called by tools/ci-extra.sh.
# Environment: TSAN_BUILD_DIR (default build-tsan), VIBFUSE_SRC (default the repo root),
# JOBS (default nproc).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
src="${VIBFUSE_SRC:-$root}"
build="${TSAN_BUILD_DIR:-$root/build-tsan}"
jobs="${JOBS:-$(nproc)}"
targets=(acquisition_stress acquisition_tests acquisition_simulated_tests history_test)

cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DVIBFUSE_SANITIZE=thread -DVIBFUSE_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" --target "${targets[@]}" -j "$jobs"

# halt_on_error: the first race fails the step; second_deadlock_stack helps read lock reports.
export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 ${TSAN_OPTIONS:-}"
export VIBFUSE_STRESS_SCALE="${VIBFUSE_STRESS_SCALE:-0.25}"  # TSan is ~10x slower
export VIBFUSE_TEST_WATCHDOG_S="${VIBFUSE_TEST_WATCHDOG_S:-300}"
for t in "${targets[@]}"; do
  echo "ci-tsan: $t"
  timeout 600 "$build/bin/$t" --gtest_brief=1
done
echo "ci-tsan: no data races reported"
