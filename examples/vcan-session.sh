#!/usr/bin/env bash
# A session on real SocketCAN: the paper's robot on vcan0, watched with the
# real can-utils candump.
#
#   1. create vcan0 if it is not there (modprobe vcan, ip link add ... type
#      vcan, ip link set up; through sudo when not root);
#   2. start the five emulated drives on it (ds402-drive-emulator --bus vcan0);
#   3. home-all (the paper's F8), then positions;
#   4. stop the drives (vcan0 is left up).
#
# Watch the bus from a second terminal while it runs:
#     candump -L vcan0          (or: ds402-can dump vcan0 --decode)
# or give --dump FILE to record the session with candump -L into FILE.
#
# Usage: examples/vcan-session.sh [--dump FILE] [BUILD_DIR]   (default build/default)
# Needs a kernel with the vcan module (not every container or VM has one; there,
# examples/home-all-demo.sh runs the same job on the ipc: bus).
set -euo pipefail

dump=
if [[ ${1:-} == --dump ]]; then
  dump=${2:?--dump needs a file name}
  shift 2
fi
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build/default}
[[ $build == /* ]] || build=$PWD/$build
config="$root/examples/robot.toml"
emulator="$build/drive_emulator/ds402-drive-emulator"
master="$build/master/ds402-master"
for f in "$emulator" "$master"; do
  [[ -x $f ]] || { echo "vcan-session: $f is missing: build first (cmake --preset default && cmake --build --preset default)" >&2; exit 2; }
done
as_root() { if [[ $(id -u) == 0 ]]; then "$@"; else sudo "$@"; fi; }

if [[ ! -e /sys/class/net/vcan0 ]]; then
  echo "== creating vcan0"
  as_root modprobe vcan || { echo "vcan-session: this kernel has no vcan module; use examples/home-all-demo.sh (ipc: bus)" >&2; exit 3; }
  as_root ip link add dev vcan0 type vcan
fi
as_root ip link set up vcan0

pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
if [[ -n $dump ]]; then
  command -v candump > /dev/null || { echo "vcan-session: --dump needs candump (apt-get install can-utils)" >&2; exit 2; }
  candump -L vcan0 > "$dump" &
  pids+=($!)
fi

echo "== starting the five drives on vcan0 (watch with: candump -L vcan0)"
log=$(mktemp)
"$emulator" --bus vcan0 --config "$config" --nodes 1-5 --log-level info 2> "$log" &
pids+=($!)
# The master's bring-up resets the nodes and waits for their boot-ups itself;
# it only needs the drives on the bus ("5 drive(s) on socketcan:vcan0").
for _ in $(seq 200); do
  grep -q "drive(s) on " "$log" && break
  kill -0 "${pids[-1]}" 2> /dev/null || break
  sleep 0.05
done
grep -q "drive(s) on " "$log" || { cat "$log" >&2; echo "vcan-session: the emulator did not start" >&2; exit 1; }

echo "== ds402-master home-all (F8)"
"$master" --bus vcan0 --config "$config" --log-level warn home-all
echo
echo "== ds402-master positions"
"$master" --bus vcan0 --config "$config" --log-level warn positions
[[ -n $dump ]] && echo "== candump recorded $(wc -l < "$dump") frames in $dump"
rm -f "$log"
