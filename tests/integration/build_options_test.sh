#!/bin/sh
# VIBFUSE_WITH_<PLUGIN> (cmake/VibfusePlugins.cmake): configures the tree in a scratch directory
# with pkg-config pointed at an empty directory, so libmodbus, libmosquitto and libsystemd look
# missing. A plugin left ON must fail the configure step with a message naming its option and
# its Debian package; with those plugins OFF the same configure succeeds and says they are off.
# Usage: build_options_test.sh SOURCE_DIR CMAKE
set -eu
src=$1
cmake=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/empty-pkgconfig"
export PKG_CONFIG_LIBDIR="$tmp/empty-pkgconfig" PKG_CONFIG_PATH=""
fail=0

configure() {  # configure NAME ARGS...: configure into $tmp/NAME, log in $tmp/NAME.log
  name=$1
  shift
  "$cmake" -S "$src" -B "$tmp/$name" -G Ninja -DVIBFUSE_BUILD_TESTS=OFF -DVIBFUSE_BUILD_BENCH=OFF \
    "$@" >"$tmp/$name.log" 2>&1
}

off="-DVIBFUSE_WITH_MODBUS=OFF -DVIBFUSE_WITH_MQTT=OFF -DVIBFUSE_WITH_SYSTEMD=OFF"
for plugin in MODBUS:libmodbus-dev MQTT:libmosquitto-dev SYSTEMD:libsystemd-dev; do
  opt=${plugin%%:*}
  pkg=${plugin#*:}
  # shellcheck disable=SC2086 # $off is a list of arguments
  if configure "$opt" $off "-DVIBFUSE_WITH_$opt=ON"; then
    echo "FAIL: VIBFUSE_WITH_$opt=ON configured without its library"
    fail=1
  elif ! grep -q "VIBFUSE_WITH_$opt is ON" "$tmp/$opt.log" || ! grep -q "$pkg" "$tmp/$opt.log"; then
    echo "FAIL: VIBFUSE_WITH_$opt: the error does not name the option and $pkg:"
    cat "$tmp/$opt.log"
    fail=1
  else
    echo "ok: VIBFUSE_WITH_$opt=ON without $pkg fails: $(grep -m1 "VIBFUSE_WITH_$opt is ON" "$tmp/$opt.log")"
  fi
done

# shellcheck disable=SC2086
if configure all-off $off; then
  if grep -q "vibfuse plugins: modbus=OFF mqtt=OFF can=ON systemd=OFF" "$tmp/all-off.log" &&
    grep -q "mqtt: VIBFUSE_WITH_MQTT=OFF, publisher not built" "$tmp/all-off.log"; then
    echo "ok: with them OFF the configure succeeds and says so"
  else
    echo "FAIL: the OFF configure does not report the plugins:"
    cat "$tmp/all-off.log"
    fail=1
  fi
else
  echo "FAIL: configure with the plugins OFF failed:"
  cat "$tmp/all-off.log"
  fail=1
fi
exit $fail
