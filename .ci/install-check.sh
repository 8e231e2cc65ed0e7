#!/usr/bin/env bash
# CI: the installed tree works on its own (issue 17 point 1). Installs BUILD_DIR
# to a temporary prefix, copies that prefix elsewhere (an installed tree is
# relocatable), renames the checkout (with the build tree in it) out of reach,
# then from the copy: the installed drives and `ds402-master home-all` on an
# ipc: bus of their own, each finding share/ds402/robot.toml beside itself;
# the installed C client of libgetabspos.so (the library finds the same file
# from its own location, dladdr); and two external consumers built against the
# prefix, one with find_package(ds402 CONFIG), one with pkg-config
# (test/install/). The checkout gets its name back at exit, whatever happens.
#
# Usage: .ci/install-check.sh [BUILD_DIR]      (default build/default; < 2 min)
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$(realpath -m -- "${1:-$root/build/default}")
tmp=$(mktemp -d)
hidden="$root.out-of-reach.$$"
pids=()
restore() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  if [ -d "$hidden" ]; then
    # Something recreated the checkout's path while it was away (a build
    # running in it): leave both for a person to sort out, and say so.
    if [ -e "$root" ]; then
      echo "install-check: FAIL: $root was recreated while the checkout was away; the checkout is at $hidden (move it back by hand; run this script only when nothing else uses the checkout)" >&2
      rm -rf "$tmp"
      exit 1
    fi
    mv "$hidden" "$root"
  fi
  rm -rf "$tmp"
}
trap restore EXIT
fail() { echo "install-check: FAIL: $*" >&2; for f in "$tmp"/*.log; do [ -f "$f" ] && { echo "--- $f" >&2; tail -n 30 "$f" >&2; }; done; exit 1; }

echo "install-check: cmake --install $build --prefix $tmp/installed"
cmake --install "$build" --prefix "$tmp/installed" > "$tmp/install.log"
cp -a "$tmp/installed" "$tmp/prefix"   # where it runs: not where it was installed
rm -rf "$tmp/installed"
cp -a "$root/test/install" "$tmp/consumers"
prefix=$tmp/prefix

mv "$root" "$hidden"
echo "install-check: the checkout is out of reach ($root does not exist)"

# What the installed layout promises (README "Installing").
for f in bin/ds402-master bin/ds402-drive-emulator bin/ds402-can bin/ds402-kinematics bin/ds402-study \
         share/ds402/robot.toml share/ds402/ds402-drive.eds share/ds402/examples/home-all-demo.sh \
         include/ds402/master/master.hpp include/ds402/getabspos.h include/ds402/config/version.hpp \
         share/bash-completion/completions/ds402-master share/man/man1/ds402-master.1; do
  [ -e "$prefix/$f" ] || fail "$f is not installed"
done
libdir=$(dirname "$(find "$prefix" -name 'libds402_master.a' | head -n 1)")
[ -n "$libdir" ] && [ -e "$libdir/libgetabspos.so" ] && [ -e "$libdir/pkgconfig/ds402.pc" ] ||
  fail "libds402_master.a, libgetabspos.so and pkgconfig/ds402.pc are not installed together"
[ -z "$(find "$prefix" -name README.md)" ] || fail "a README.md is installed"

# ---- the installed demo: drives and home-all on an ipc: bus of their own --------------------
export DS402_IPC_DIR=$tmp/ipc
mkdir -m 700 "$DS402_IPC_DIR"
unset DS402_CONFIG DS402_BUS
"$prefix/bin/ds402-drive-emulator" --bus ipc:install --time-scale 10 > "$tmp/emulator.log" 2>&1 &
pids+=("$!")
for _ in $(seq 1 500); do [ -S "$DS402_IPC_DIR/install.sock" ] && break; sleep 0.02; done
[ -S "$DS402_IPC_DIR/install.sock" ] || fail "the installed emulator did not serve ipc:install"
"$prefix/bin/ds402-master" --bus ipc:install home-all > "$tmp/home-all.log" 2>&1 ||
  fail "the installed ds402-master home-all failed"
grep -q "^Home complete (5 axes" "$tmp/home-all.log" || fail "home-all did not say Home complete"
DS402_BUS=ipc:install "$prefix/libexec/ds402/getabspos_client" "$libdir/libgetabspos.so" \
  > "$tmp/client.log" 2>&1 || fail "the installed C client of libgetabspos.so failed"
grep -q "status 0 (ok)" "$tmp/client.log" || fail "GetAbsolutePosition did not return status 0"
echo "install-check: installed home-all and GetAbsolutePosition: ok"
DEMO_TIME_SCALE=10 "$prefix/share/ds402/examples/home-all-demo.sh" > "$tmp/demo.log" 2>&1 ||
  fail "the installed examples/home-all-demo.sh failed"
grep -q "^Home complete (5 axes" "$tmp/demo.log" || fail "the installed demo did not say Home complete"
echo "install-check: the installed home-all-demo.sh: ok"

# ---- external consumers: find_package(ds402 CONFIG) and pkg-config --------------------------
cmake -S "$tmp/consumers/cmake" -B "$tmp/consumer-cmake" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$tmp/consumer-cmake.log" 2>&1 || fail "find_package(ds402 CONFIG) failed"
cmake --build "$tmp/consumer-cmake" -j2 >> "$tmp/consumer-cmake.log" 2>&1 ||
  fail "the find_package consumer did not build"
DS402_CONFIG=$prefix/share/ds402/robot.toml "$tmp/consumer-cmake/consumer" > "$tmp/consumer-run.log" 2>&1 ||
  fail "the find_package consumer failed"
export PKG_CONFIG_PATH=$libdir/pkgconfig
# shellcheck disable=SC2046
c++ -std=c++20 -o "$tmp/consumer-pc" "$tmp/consumers/consumer.cpp" $(pkg-config --cflags --libs ds402) \
  > "$tmp/consumer-pc.log" 2>&1 || fail "the pkg-config consumer did not build"
DS402_CONFIG=$prefix/share/ds402/robot.toml "$tmp/consumer-pc" >> "$tmp/consumer-pc.log" 2>&1 ||
  fail "the pkg-config consumer failed"
echo "install-check: find_package and pkg-config consumers: ok"
