#!/bin/bash
# End to end: ds402-master move jogs one axis of the emulator over an ipc: bus
# of its own. Profile position to an absolute target in output degrees (the
# drive stands within its position window 0x6067 of it), cyclic synchronous
# position by a relative distance (exactly there: the master's last set
# point), profile velocity and cyclic synchronous velocity for a duration (and
# a run that would end beyond the travel, refused), and the refusals: a target beyond the axis's travel (exit 2, before
# anything is sent: the drive is not reset), an unknown axis, a mode it does
# not run.
#
# Usage: master_move.sh DS402_MASTER DS402_DRIVE_EMULATOR ROBOT_TOML
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

master=${1:?usage: master_move.sh ds402-master ds402-drive-emulator robot.toml}
emulator=${2:?missing ds402-drive-emulator}
config=${3:?missing robot.toml}
fail_files="*.out *.err *.json"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

json_true() { jq -e "$1" "$2" > /dev/null || fail "$2: expected $1"; }

"$emulator" --bus ipc:move --config "$config" --nodes 1-5 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 20 "the emulator's hub socket" test -S "$work/move.sock"
m() { timeout 60 "$master" --bus ipc:move --config "$config" "$@"; }

# ---- profile position, absolute, output degrees ------------------------------------
m move x --target 10 --deg --json > "$work/pp.json" 2> "$work/pp.err" || fail "move x --target 10 --deg exited with $?"
# 10 deg x 16000 counts x 100 / 360 = 44444.4: the target is 44444 counts.
json_true '.ok == true and .mode == "pp" and .axis.node == 1 and .axis.target_counts == 44444' "$work/pp.json"
json_true '(.axis.position_counts - 44444 | fabs) <= 10 and .axis.profile_velocity > 0 and .axis.arrival_ms > 0' \
  "$work/pp.json"

# ---- cyclic synchronous position, relative -------------------------------------------
m move y --target -2000 --relative --mode csp --json > "$work/csp.json" 2> "$work/csp.err" ||
  fail "move y --target -2000 --relative --mode csp exited with $?"
json_true '.ok == true and .mode == "csp" and .axis.target_counts == .axis.start_counts - 2000' "$work/csp.json"
json_true '.axis.position_counts == .axis.target_counts and .axis.profile_velocity == null' "$work/csp.json"

# ---- profile velocity for a duration ------------------------------------------------------
# z from 0: 20000 counts/s for 0.5 s, the ramps (0x6083 = 0x6084 = 100000) adding and
# taking 2000 counts each: about 10000 counts on.
m move z --mode pv --target 20000 --duration 0.5 --json > "$work/pv.json" 2> "$work/pv.err" ||
  fail "move z --mode pv exited with $?"
json_true '.ok == true and .mode == "pv" and .axis.target_velocity == 20000 and .axis.fastest_velocity >= 19000' \
  "$work/pv.json"
json_true '(.axis.position_counts - .axis.start_counts - 10000 | fabs) <= 1000' "$work/pv.json"
# a in cyclic synchronous velocity on the master's SYNC: 30000 counts/s for 0.5 s, the drive
# reaching and leaving it at its corner acceleration: about 15000 counts on.
m move a --mode csv --target 30000 --duration 0.5 --json > "$work/csv.json" 2> "$work/csv.err" ||
  fail "move a --mode csv exited with $?"
json_true '.ok == true and .mode == "csv" and .axis.fastest_velocity >= 29000' "$work/csv.json"
json_true '(.axis.position_counts - .axis.start_counts - 15000 | fabs) <= 1000' "$work/csv.json"
m move z --mode pv --target 500000 --duration 10 > "$work/pv-far.out" 2> "$work/pv-far.err"
[ $? -eq 2 ] || fail "a pv run that would end beyond the travel did not exit 2"
grep -q "outside its travel" "$work/pv-far.err" || fail "the pv refusal does not say why"

# The positions the drives report afterwards are where they were moved.
m positions --json > "$work/positions.json" 2> "$work/positions.err"
json_true '(.axes[0].position_counts - 44444 | fabs) <= 10' "$work/positions.json"

# ---- refusals ---------------------------------------------------------------------------
resets_before=$(grep -c "local node 3: reset communication" "$work/emulator.err")
m move z --target 200 --deg > "$work/travel.out" 2> "$work/travel.err"
[ $? -eq 2 ] || fail "a target beyond the travel did not exit 2"
grep -q "outside the travel of axis z (-175 .. 175 deg" "$work/travel.err" || fail "the travel refusal does not say why"
resets_after=$(grep -c "local node 3: reset communication" "$work/emulator.err")
[ "$resets_before" -eq "$resets_after" ] || fail "the refused move reached the bus (the drive was reset)"
m move q --target 1 --json > "$work/axis.json" 2> "$work/axis.err"
[ $? -eq 2 ] || fail "an unknown axis did not exit 2"
json_true '.ok == false and (.error | test("\"q\" is not an axis"))' "$work/axis.json"
m move x --target 1 --mode cst > "$work/mode.out" 2> "$work/mode.err"
[ $? -eq 2 ] || fail "--mode cst did not exit 2"
grep -q -- "--mode cst: use pp" "$work/mode.err" || fail "the mode refusal does not name the modes"

echo "ok: move in pp (absolute, degrees), csp (relative), pv and csv (a duration); travel, axis and mode refused with exit 2"
