#!/bin/bash
# End to end with the real programs on an ipc: bus of its own: the drive
# emulator (five drives of examples/robot.toml, serving the hub), then
# ds402-master home-all (the paper's F8), positions, status and accuracy, and
# GetAbsolutePosition through the C client; then the documented failures:
# an unknown axis (exit 2), a missing node (exit 4), no hub (exit 3).
#
# Usage: master_home_all.sh DS402_MASTER DS402_DRIVE_EMULATOR ROBOT_TOML [GETABSPOS_CLIENT LIBGETABSPOS]
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

master=${1:?usage: master_home_all.sh ds402-master ds402-drive-emulator robot.toml [client lib]}
emulator=${2:?missing ds402-drive-emulator}
config=${3:?missing robot.toml}
client=${4:-}
library=${5:-}
fail_files="*.out *.err *.json"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

json_true() { jq -e "$1" "$2" > /dev/null || fail "$2: expected $1"; }

# ---- the drives -------------------------------------------------------------------
"$emulator" --bus ipc:e2e --config "$config" --nodes 1-5 --time-scale 10 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 20 "the emulator's hub socket" test -S "$work/e2e.sock"

m() { timeout 120 "$master" --bus ipc:e2e --config "$config" "$@"; }

# ---- F8: home all axes ---------------------------------------------------------
m --json home-all > "$work/home.json" 2> "$work/home.err"
status=$?
[ $status -eq 0 ] || fail "home-all exited with $status"
json_true '.ok == true and .message == "Home complete"' "$work/home.json"
json_true '.schema == "ds402-master/home-all/1" and (.version | length) > 0' "$work/home.json"
json_true '[.axes[] | select(.complete and .message == "Home complete")] | length == 5' "$work/home.json"
json_true '[.axes[] | select(.switch_to_index.distance_counts > 0)] | length == 5' "$work/home.json"
json_true '[.axes[] | select((.position_deg | fabs) < 3.6)] | length == 5' "$work/home.json"

# The plain form says it too, once per axis.
m home x > "$work/home_x.out" 2> "$work/home_x.err" || fail "home x failed"
grep -q "^x .*Home complete  method  3" "$work/home_x.out" || fail "home x did not say Home complete"

# ---- read back -----------------------------------------------------------------------
m --json positions > "$work/positions.json" 2> "$work/positions.err" || fail "positions failed"
json_true '[.axes[] | select(.homed)] | length == 5' "$work/positions.json"
m status > "$work/status.out" 2> "$work/status.err" || fail "status failed"
[ "$(grep -c 'Operation enabled' "$work/status.out")" -eq 5 ] || fail "status does not show 5 enabled drives"
m --json accuracy > "$work/accuracy.json" 2> "$work/accuracy.err" || fail "accuracy failed"
json_true '.trajectory | length == 11' "$work/accuracy.json"
m sdo read 3 6098 > "$work/sdo.out" 2> "$work/sdo.err" || fail "sdo read failed"
grep -q "node 3 0x6098:00 = 5  \[INTEGER8\]" "$work/sdo.out" ||
  fail "sdo read 3 6098 did not show method 5 as the INTEGER8 of the drive's EDS"
# 0x6064 is INTEGER32: a position below zero reads as a negative number, not as 0xFFFF....
m sdo write 1 607A -24 > /dev/null 2> "$work/sdo_write.err" || fail "sdo write 1 607A -24 failed"
m sdo read 1 607A > "$work/sdo_signed.out" 2> "$work/sdo_signed.err" || fail "sdo read 1 607A failed"
grep -q "node 1 0x607A:00 = -24  \[INTEGER32\]" "$work/sdo_signed.out" ||
  fail "sdo read 1 607A did not show -24 as INTEGER32"
m --json sdo read 1 6064 > "$work/sdo_6064.json" 2> "$work/sdo_6064.err" || fail "sdo read 1 6064 failed"
json_true '.schema == "ds402-master/sdo-read/1" and .type == "INTEGER32" and (.value | type) == "number"' \
  "$work/sdo_6064.json"

if [ -n "$client" ] && [ -n "$library" ]; then
  DS402_BUS=ipc:e2e DS402_CONFIG=$config timeout 20 "$client" "$library" > "$work/client.out" 2> "$work/client.err"
  status=$?
  [ $status -eq 0 ] || fail "getabspos_client returned $status"
  grep -q "status 0 (ok)" "$work/client.out" || fail "GetAbsolutePosition did not return ok"
fi

# ---- PLCopen blocks (home --plcopen) --------------------------------------------------
# x has a positive home switch (method 3): HomeAbsSwitch positive, leaving it
# moving - is the drive's method 19; forced master-driven, the same edge.
m --json home x --plcopen HomeAbsSwitch --direction positive --switch-mode edge-off-inverse \
  > "$work/plc_drive.json" 2> "$work/plc_drive.err" || fail "home x --plcopen HomeAbsSwitch failed"
json_true '.ok == true and .axis.complete and .axis.method == 19' "$work/plc_drive.json"
json_true '.axis.plcopen.execution == "drive method 19"' "$work/plc_drive.json"
m --json home x --plcopen HomeAbsSwitch --direction positive --switch-mode edge-off-inverse \
  --execution master > "$work/plc_master.json" 2> "$work/plc_master.err" ||
  fail "home x --plcopen HomeAbsSwitch --execution master failed"
json_true '.ok == true and .axis.complete and .axis.plcopen.execution == "master-driven"' \
  "$work/plc_master.json"
m home x --plcopen HomeDirect --set-position 100 > "$work/plc_direct.out" 2> "$work/plc_direct.err" ||
  fail "home x --plcopen HomeDirect failed"
grep -q "^x .*Home complete  PLCopen HomeDirect (drive method 37)" "$work/plc_direct.out" ||
  fail "home x --plcopen HomeDirect did not say Home complete with drive method 37"
m home x --plcopen HomeAbsSwitch --switch-mode sideways > /dev/null 2> "$work/plc_bad.err"
[ $? -eq 2 ] || fail "a bad --switch-mode did not exit with 2"
grep -q -- "--switch-mode sideways: give one of on, off, edge-on" "$work/plc_bad.err" ||
  fail "a bad --switch-mode is not named with the allowed values"
# No drive method enters the positive limit moving +: forcing one is a bad argument.
m home x --plcopen HomeLimitSwitch --direction positive --switch-mode edge-on --execution drive \
  > "$work/plc_forced.out" 2> "$work/plc_forced.err"
[ $? -eq 2 ] || fail "a forced drive method without a match did not exit with 2"
grep -q "ErrorID 0x0201 InvalidParameter" "$work/plc_forced.out" || fail "ErrorID 0x0201 not reported"
m home x --switch-mode edge-on > /dev/null 2> "$work/plc_stray.err"
[ $? -eq 2 ] || fail "--switch-mode without --plcopen did not exit with 2"

# ---- failures, each with its exit code and what to do ------------------------------
m home q > /dev/null 2> "$work/bad.err"
[ $? -eq 2 ] || fail "an unknown axis did not exit with 2"
grep -q '"q" is not an axis' "$work/bad.err" || fail "an unknown axis is not named"

sed 's/^node = 5 /node = 9 /' "$config" > "$work/missing.toml"
timeout 120 "$master" --bus ipc:e2e --config "$work/missing.toml" home-all > /dev/null 2> "$work/missing.err"
[ $? -eq 4 ] || fail "a missing node did not exit with 4"
grep -q "no boot-up from node 9 (b)" "$work/missing.err" || fail "the missing node is not named"

timeout 20 "$master" --bus ipc:no-such-hub --config "$config" positions > /dev/null 2> "$work/nohub.err"
[ $? -eq 3 ] || fail "a missing hub did not exit with 3"
grep -q "ds402-can hub ipc:no-such-hub" "$work/nohub.err" || fail "a missing hub's message does not say what to do"

echo "ok: home-all, PLCopen, positions, status, accuracy, sdo and GetAbsolutePosition over ipc:e2e"
