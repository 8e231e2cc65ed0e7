#!/usr/bin/env bash
# The main job: the paper's robot, homed and read out.
#
#   1. start the five emulated CiA 402 drives of examples/robot.toml
#      (ds402-drive-emulator), which serves an ipc: bus of its own;
#   2. ds402-master home-all: bring-up, then all axes homed together (the
#      paper's F8), with the per-axis "Home complete" report;
#   3. GetAbsolutePosition through libgetabspos.so, loaded with dlopen by the
#      C client examples/getabspos_client.c, as a CNC controller would;
#   4. ds402-master accuracy: the homing error of each axis (believed - true,
#      from the emulator's simulation-only truth object 0x4000) and the tool
#      error it causes along the paper's trajectory (Tables I/II);
#   5. ds402-master trajectory: the robot commanded to HOME..P10, per point
#      the nominal, believed and true tool points and the error true - nominal
#      (the paper's experiment, Tables IV-VII);
#   6. stop the emulator.
#
# Usage: examples/home-all-demo.sh [BUILD_DIR]      (default build/default)
#    or: <prefix>/share/ds402/examples/home-all-demo.sh   (installed: the
#        programs of <prefix>/bin, no BUILD_DIR)
# Environment: DEMO_TIME_SCALE (default 1: real time) runs the drives' physics
# that much faster; CAN timing stays real-time either way.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
if [[ -f $here/../robot.toml && -x $here/../../../bin/ds402-master ]]; then
  # Installed (cmake --install): <prefix>/share/ds402/examples/ is where this runs from.
  if [[ $# -gt 0 ]]; then
    echo "home-all-demo: installed, it runs the programs of its own prefix: give no BUILD_DIR" >&2
    exit 2
  fi
  prefix=$(cd "$here/../../.." && pwd)
  config="$prefix/share/ds402/robot.toml"
  emulator="$prefix/bin/ds402-drive-emulator"
  master="$prefix/bin/ds402-master"
  client="$prefix/libexec/ds402/getabspos_client"
  library=$(find "$prefix/lib" "$prefix/lib64" -name libgetabspos.so -print -quit 2>/dev/null || true)
  hint="reinstall (cmake --install BUILD_DIR --prefix $prefix)"
else
  root=$(cd "$here/.." && pwd)
  build=$(realpath -m -- "${1:-$root/build/default}")
  config="$root/examples/robot.toml"
  emulator="$build/drive_emulator/ds402-drive-emulator"
  master="$build/master/ds402-master"
  client="$build/examples/getabspos_client"
  library="$build/master/libgetabspos.so"
  hint="build first (cmake --preset default && cmake --build --preset default)"
fi

for f in "$emulator" "$master" "$client" "$library"; do
  if [[ -z $f || ! -e $f ]]; then
    echo "home-all-demo: ${f:-libgetabspos.so} is missing: $hint" >&2
    exit 2
  fi
done

work=$(mktemp -d)
export DS402_IPC_DIR=$work
bus=ipc:demo
emulator_pid=
cleanup() {
  if [[ -n $emulator_pid ]]; then
    kill -TERM "$emulator_pid" 2>/dev/null || true
    wait "$emulator_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

echo "== starting the five drives on $bus (log: emulator.log in $work)"
"$emulator" --bus "$bus" --config "$config" --nodes 1-5 --time-scale "${DEMO_TIME_SCALE:-1}" \
  > "$work/emulator.log" 2>&1 &
emulator_pid=$!
for _ in $(seq 1 500); do
  [[ -S $work/demo.sock ]] && break
  if ! kill -0 "$emulator_pid" 2>/dev/null; then
    cat "$work/emulator.log" >&2
    echo "home-all-demo: the emulator stopped before serving its bus" >&2
    exit 3
  fi
  sleep 0.02
done
[[ -S $work/demo.sock ]] || { echo "home-all-demo: the emulator did not serve $bus within 10 s" >&2; exit 3; }

echo
echo "== ds402-master home-all (F8)"
"$master" --bus "$bus" --config "$config" --log-level warn home-all

echo
echo "== GetAbsolutePosition (libgetabspos.so through dlopen)"
DS402_BUS=$bus DS402_CONFIG=$config "$client" "$library"

echo
echo "== ds402-master accuracy: the homing error (truth) and the tool error it causes"
"$master" --bus "$bus" --config "$config" --log-level warn accuracy

echo
echo "== ds402-master trajectory: the homed robot commanded to HOME..P10"
"$master" --bus "$bus" --config "$config" --log-level warn trajectory
