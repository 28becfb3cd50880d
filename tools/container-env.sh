#!/usr/bin/env bash
# Container engine for the image test on machines without a registry or a docker daemon: podman
# with runc (crun fails on hybrid-cgroup kernels) and a local Debian 12 base image made by
# mmdebstrap from the Debian mirror, tagged debian:12 and debian:12-slim so docker/Dockerfile is
# built unchanged with --pull=never. Source it: defines `pm` (podman with runc).
# Usage: source tools/container-env.sh
export DEBIAN_FRONTEND=noninteractive
if ! command -v podman >/dev/null || ! command -v runc >/dev/null || ! command -v mmdebstrap >/dev/null; then
  apt-get install -y -q --no-install-recommends podman runc mmdebstrap uidmap >/dev/null
fi
export CONTAINERS_CONF=${CONTAINERS_CONF:-/etc/containers/vibfuse-ci.conf}
if [ ! -f "$CONTAINERS_CONF" ]; then
  mkdir -p "$(dirname "$CONTAINERS_CONF")"
  # No per-container ulimits and cgroupfs: what works in the CI's nested sandbox.
  printf '[containers]\ndefault_ulimits = []\n[engine]\ncgroup_manager = "cgroupfs"\n' >"$CONTAINERS_CONF"
fi
pm() { podman --runtime runc "$@"; }
if ! pm image exists docker.io/library/debian:12; then
  base_tar=$(mktemp --suffix=.tar)
  mmdebstrap --variant=minbase --include=ca-certificates bookworm "$base_tar" >/dev/null 2>&1
  pm import "$base_tar" docker.io/library/debian:12 >/dev/null
  pm tag docker.io/library/debian:12 docker.io/library/debian:12-slim
  rm -f "$base_tar"
fi
