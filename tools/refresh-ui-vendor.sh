#!/usr/bin/env bash
# Refreshes the vendored web-UI libraries (outputs/web/ui/vendor/) from npm, at the versions pinned
# by package.json and package-lock.json there. The build never runs npm: the copied files are
# committed and embedded into vibfused by CMake (cmake/EmbedAssets.cmake).
# Usage: tools/refresh-ui-vendor.sh   (needs npm; change the version in package.json first to move)
set -euo pipefail
cd "$(dirname "$0")/../outputs/web/ui/vendor"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp package.json package-lock.json "$tmp/"
(cd "$tmp" && npm ci --no-audit --no-fund --ignore-scripts)
cp "$tmp/node_modules/uplot/dist/uPlot.iife.min.js" "$tmp/node_modules/uplot/dist/uPlot.min.css" .
cp "$tmp/node_modules/uplot/LICENSE" uPlot.LICENSE
echo "refreshed: uplot $(node -p "require('$tmp/node_modules/uplot/package.json').version")"
