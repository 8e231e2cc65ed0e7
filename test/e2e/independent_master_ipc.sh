#!/bin/sh
# End to end: independent_master.sh (a CiA 402 master that knows only the
# standards) homes all five drives of ds402-drive-emulator over an ipc: bus,
# with `ds402-can send` as its cansend and `ds402-can dump -L` as its candump.
# CI runs the same master over vcan0 with the real can-utils
# (.ci/vcan-independent-master.sh).
#
# Usage: independent_master_ipc.sh EMULATOR DS402-CAN ROBOT.TOML
set -u
emulator=${1:?usage: independent_master_ipc.sh EMULATOR DS402-CAN ROBOT.TOML}
can=${2:?usage: independent_master_ipc.sh EMULATOR DS402-CAN ROBOT.TOML}
config=${3:?usage: independent_master_ipc.sh EMULATOR DS402-CAN ROBOT.TOML}
here=$(dirname "$0")
work=$(mktemp -d)
export DS402_IPC_DIR=$work
"$emulator" --bus ipc:independent --nodes 1-5 --config "$config" --time-scale 10 --log-level warn \
  > "$work/emulator.log" 2>&1 &
emu=$!
trap 'kill "$emu" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"' EXIT
i=0
until [ -S "$work/independent.sock" ]; do
  i=$((i + 1))
  [ $i -gt 1000 ] && { echo "FAIL: the emulator did not serve ipc:independent within 20 s" >&2; cat "$work/emulator.log" >&2; exit 1; }
  sleep 0.02
done
WORK=$work HOMING_TIMEOUT=60 sh "$here/independent_master.sh" \
  "$can send ipc:independent" "$can dump ipc:independent -L" 1 2 3 4 5
status=$?
[ $status -eq 0 ] || { echo "--- emulator log" >&2; cat "$work/emulator.log" >&2; }
exit $status
