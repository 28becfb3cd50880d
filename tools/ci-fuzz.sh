#!/usr/bin/env bash
# Bounded libFuzzer runs: builds every fuzz target with clang in its own build dir, replays each
# kept corpus (regressions), then fuzzes each target for FUZZ_SECONDS (default 30). New inputs
# that add coverage go to a scratch dir, not into the kept corpus; a crash fails the run and
# leaves its reproducer in $BUILD/artifacts/ (turn it into a regression: copy it into
# tests/fuzz/corpus/<corpus>/, fix, and tests/<area> replays it in the normal build).
# Usage: tools/ci-fuzz.sh [seconds]
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-${FUZZ_SECONDS:-30}}
build=${FUZZ_BUILD_DIR:-build-fuzz}

cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DVIBFUSE_FUZZ=ON \
  -DVIBFUSE_BUILD_BENCH=OFF >"$build.configure.log" 2>&1 || { cat "$build.configure.log"; exit 1; }

# target:corpus directory (under tests/fuzz/corpus)
targets=(fuzz_can_frame:can fuzz_candump:candump fuzz_registers:registers fuzz_config:config
  fuzz_csv:csv fuzz_stream_msg:stream_msg fuzz_http_route:http_route)
all_targets=$(ninja -C "$build" -t targets all 2>/dev/null || true)
present=()
for tc in "${targets[@]}"; do
  t=${tc%%:*}
  if grep -q "^$t:" <<<"$all_targets"; then present+=("$tc"); fi
done
[ ${#present[@]} -gt 0 ] || { echo "ci-fuzz: no fuzz targets configured"; exit 1; }
cmake --build "$build" -j "$(nproc)" --target "${present[@]%%:*}"

mkdir -p "$build/artifacts"
# One target: replay its kept corpus, then fuzz it. Targets run $jobs at a time (libFuzzer uses
# one core each), so the step takes about ceil(7 / cores) x the budget instead of 7 x.
fuzz_one() {
  local t=$1 corpus=$2
  echo "ci-fuzz: $t: replaying $corpus, then fuzzing for ${secs} s"
  "$build/bin/$t" -runs=0 "$corpus" >"$build/$t.replay.log" 2>&1 ||
    { tail -n 60 "$build/$t.replay.log"; echo "ci-fuzz: $t FAILED (corpus replay)"; return 1; }
  local scratch=$build/corpus/$t
  mkdir -p "$scratch"
  "$build/bin/$t" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
    -artifact_prefix="$build/artifacts/$t-" -print_final_stats=1 "$scratch" "$corpus" \
    2>"$build/$t.log" || { tail -n 60 "$build/$t.log"; echo "ci-fuzz: $t FAILED"; return 1; }
  echo "ci-fuzz: $t: $(grep -E 'stat::number_of_executed_units' "$build/$t.log" | tail -n 1)"
}
jobs=${FUZZ_JOBS:-$(nproc)}
pids=()
names=()
failed=0
for tc in "${present[@]}"; do
  t=${tc%%:*}
  fuzz_one "$t" "tests/fuzz/corpus/${tc##*:}" &
  pids+=($!)
  names+=("$t")
  if [ ${#pids[@]} -ge "$jobs" ]; then
    wait "${pids[0]}" || { echo "ci-fuzz: ${names[0]} failed"; failed=1; }
    pids=("${pids[@]:1}")
    names=("${names[@]:1}")
  fi
done
for k in "${!pids[@]}"; do
  wait "${pids[$k]}" || { echo "ci-fuzz: ${names[$k]} failed"; failed=1; }
done
[ "$failed" -eq 0 ] || exit 1
echo "ci-fuzz: all fuzz targets passed"
