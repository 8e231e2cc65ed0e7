#!/bin/bash
# End to end: the paper's experiment with the real programs on an ipc: bus of
# its own. ds402-master trajectory --home homes all axes, visits HOME..P10 and
# reports nominal / believed / true tool points per point (true from the
# emulator's 0x4000); with switch + index homing the worst true error is at
# most 4 um plus the positioning deviation it reports. Then: cyclic
# synchronous position, switch-only homing (methods 19/21: the switch's
# spread), not homed (exit 2, names --home), and a drive emulator started
# with --no-truth (truth unavailable, the run still completes).
#
# Usage: master_trajectory.sh DS402_MASTER DS402_DRIVE_EMULATOR ROBOT_TOML
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

master=${1:?usage: master_trajectory.sh ds402-master ds402-drive-emulator robot.toml}
emulator=${2:?missing ds402-drive-emulator}
config=${3:?missing robot.toml}
fail_files="*.out *.err *.json *.csv"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

json_true() { jq -e "$1" "$2" > /dev/null || fail "$2: expected $1"; }

start_drives() {  # BUS_NAME [emulator options...]
  local name=$1
  shift
  "$emulator" --bus "ipc:$name" --config "$config" --nodes 1-5 --time-scale 10 "$@" \
    > "$work/emulator-$name.out" 2> "$work/emulator-$name.err" &
  pids+=("$!")
  wait_for 20 "the emulator's hub socket $name" test -S "$work/$name.sock"
}

start_drives traj
m() { timeout 150 "$master" --bus ipc:traj --config "$config" "$@"; }

# ---- switch + index (the configuration's methods 3/5), profile position ------------
m --json trajectory --home --csv "$work/run.csv" --plot "$work/run.png" \
  > "$work/pp.json" 2> "$work/pp.err"
status=$?
[ $status -eq 0 ] || fail "trajectory --home exited with $status"
json_true '.ok == true and (.runs | length) == 1' "$work/pp.json"
json_true '.runs[0].points | length == 11' "$work/pp.json"
json_true '[.runs[0].points[].point] == ["HOME","P1","P2","P3","P4","P5","P6","P7","P8","P9","P10"]' "$work/pp.json"
json_true '.runs[0].truth_available == true' "$work/pp.json"
json_true '[.runs[0].points[] | select(.true != null and .believed != null and .nominal != null and .error_mm != null)] | length == 11' "$work/pp.json"
json_true '[.runs[0].homing_error[] | select(.homing_error_counts != null)] | length == 5' "$work/pp.json"
json_true '.runs[0].worst_error_mm <= 0.004 + .runs[0].worst_positioning_mm' "$work/pp.json"
[ "$(wc -l < "$work/run.csv")" -eq 12 ] || fail "the CSV does not have a header and 11 rows"
if command -v gnuplot > /dev/null; then
  [ -s "$work/run.png" ] || fail "no PNG written"
  head -c 8 "$work/run.png" | od -An -c | grep -q "P   N   G" || fail "run.png is not a PNG"
fi

# The table, in words.
m trajectory --points HOME,P1-P2 > "$work/table.out" 2> "$work/table.err" || fail "trajectory (table) failed"
grep -q "Tables IV/V" "$work/table.out" || fail "the table does not name Tables IV/V"
grep -q "^homing error (0x4000:4, believed - true):" "$work/table.out" || fail "no homing error line"
grep -q "^P2 " "$work/table.out" || fail "the table has no P2 row"

# ---- cyclic synchronous position on SYNC -------------------------------------------
m --json trajectory --mode csp --points HOME,P1-P3 > "$work/csp.json" 2> "$work/csp.err" ||
  fail "trajectory --mode csp failed"
json_true '.runs[0].mode == "csp" and (.runs[0].points | length) == 4' "$work/csp.json"
json_true '.runs[0].worst_error_mm <= 0.004 + .runs[0].worst_positioning_mm' "$work/csp.json"

# ---- accuracy: the homing error from truth, and what it does along the trajectory -----
m --json accuracy > "$work/accuracy.json" 2> "$work/accuracy.err" || fail "accuracy failed"
json_true '.truth_available == true and .quantity == "homing error propagation"' "$work/accuracy.json"
json_true '[.joints[] | select(.homing_error_counts != null)] | length == 5' "$work/accuracy.json"

# ---- switch only (methods 19/21): the switch's spread --------------------------------
# --switch-only homes each axis with its method without the index (3 -> 19, 5 -> 21)
# and the master writes 0x607C = the switch's nominal release edge (+-1.8 deg).
timeout 150 "$master" --bus ipc:traj --config "$config" --json trajectory --home --switch-only \
  --points HOME,P5,P10 > "$work/switch.json" 2> "$work/switch.err" || fail "switch-only trajectory failed"
json_true '.runs[0].truth_available == true and (.runs[0].points | length) == 3' "$work/switch.json"
# Its homing error is the switch's repeatability, not a count or two ...
json_true '[.runs[0].homing_error[] | .homing_error_counts | fabs] | max > 2' "$work/switch.json"
# ... and the tool shows that spread (the micro switch's 200 um at the lever: up to ~3 mm at the
# tool), not the 23-31 mm of the switch edges' 1.8 deg that 0x607C = 0 left.
json_true '.runs[0].worst_error_mm < 5' "$work/switch.json"

# ---- not homed: exit 2, and the message names --home --------------------------------
m nmt reset all > /dev/null 2>&1 || fail "nmt reset all failed"
wait_for 20 "the drives' boot-up after reset" m status
m trajectory > /dev/null 2> "$work/nothomed.err"
[ $? -eq 2 ] || fail "trajectory on unhomed drives did not exit with 2"
grep -q "not homed" "$work/nothomed.err" || fail "not homed is not said"
grep -q -- "--home" "$work/nothomed.err" || fail "the not-homed error does not name --home"

# ---- a drive without 0x4000 (--no-truth): truth unavailable, the run completes -------
start_drives notruth --no-truth
timeout 150 "$master" --bus ipc:notruth --config "$config" --json trajectory --home --points HOME,P1 \
  > "$work/notruth.json" 2> "$work/notruth.err" || fail "trajectory on --no-truth drives failed"
json_true '.ok == true and .runs[0].truth_available == false' "$work/notruth.json"
json_true '.runs[0].truth_note | test("truth unavailable")' "$work/notruth.json"
json_true '[.runs[0].points[] | select(.true == null and .error_mm == null)] | length == 2' "$work/notruth.json"
json_true '.runs[0].worst_error_mm == null' "$work/notruth.json"

echo "ok: trajectory (pp, csp), accuracy from truth, switch-only spread, not homed, --no-truth over ipc:"
