#!/usr/bin/env bash
# The container image is real: builds docker/Dockerfile's `prebuilt` target around the vibfused
# that `make test` compiled (so CI does not compile it twice; the runtime stage is the same one
# the default target uses), runs it, checks that /metrics serves fused samples as the
# unprivileged user, then stops it and checks it exits 0 within its grace period. Needs root
# (podman, the local base image: tools/container-env.sh). Called by tools/ci-extra.sh.
# Environment: VIBFUSED (default build/bin/vibfused), GRACE_S (default 10).
set -euo pipefail
cd "$(dirname "$0")/.."
vibfused=${VIBFUSED:-build/bin/vibfused}
grace=${GRACE_S:-10}
name=vibfused-ci-$$
[ -x "$vibfused" ] || { echo "ci-container: $vibfused missing (run make build first)"; exit 1; }
# shellcheck source=tools/container-env.sh
source tools/container-env.sh

ctx=$(mktemp -d)
cleanup() {
  pm rm -f "$name" >/dev/null 2>&1 || true
  rm -rf "$ctx"
}
trap cleanup EXIT
mkdir -p "$ctx/docker" "$ctx/build/bin"
cp docker/vibfused.yaml "$ctx/docker/"
strip -o "$ctx/build/bin/vibfused" "$vibfused"
pm build --pull=never --network host -f docker/Dockerfile --target prebuilt -t vibfused:ci "$ctx"

pm run -d --name "$name" --network host vibfused:ci >/dev/null
fused=""
for _ in $(seq 1 100); do
  fused=$(curl -sf http://127.0.0.1:9787/metrics 2>/dev/null |
    awk '/^vibfuse_channel_samples_fused_total/ && $2 > 0 {print $2; exit}') || true
  [ -n "$fused" ] && break
  sleep 0.3
done
[ -n "$fused" ] || { pm logs "$name"; echo "ci-container: no fused samples on /metrics"; exit 1; }
uid=$(pm exec "$name" id -u)
[ "$uid" != 0 ] || { echo "ci-container: the daemon runs as root in the image"; exit 1; }

t0=$(date +%s%N)
pm stop -t "$grace" "$name" >/dev/null
dt_ms=$(( ($(date +%s%N) - t0) / 1000000 ))
rc=$(pm inspect --format '{{.State.ExitCode}}' "$name")
pm logs "$name" 2>&1 | tail -n 3
[ "$rc" = 0 ] || { echo "ci-container: exit code $rc after SIGTERM"; exit 1; }
[ "$dt_ms" -lt $((grace * 1000)) ] ||
  { echo "ci-container: stop took ${dt_ms} ms (grace ${grace} s): killed, not stopped"; exit 1; }
echo "ci-container: image serves /metrics (fused_total ${fused}, uid ${uid}), stopped in ${dt_ms} ms with exit 0"
