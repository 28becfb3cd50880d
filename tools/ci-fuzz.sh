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
for tc in "${present[@]}"; do
  t=${tc%%:*}
  corpus=tests/fuzz/corpus/${tc##*:}
  echo "ci-fuzz: $t: replaying $corpus"
  "$build/bin/$t" -runs=0 "$corpus"
  scratch=$build/corpus/$t
  mkdir -p "$scratch"
  echo "ci-fuzz: $t: fuzzing for ${secs} s"
  "$build/bin/$t" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
    -artifact_prefix="$build/artifacts/$t-" -print_final_stats=1 "$scratch" "$corpus" \
    2>"$build/$t.log" || { tail -n 60 "$build/$t.log"; echo "ci-fuzz: $t FAILED"; exit 1; }
  grep -E 'stat::number_of_executed_units|Done' "$build/$t.log" | tail -n 2 || true
done
echo "ci-fuzz: all fuzz targets passed"
