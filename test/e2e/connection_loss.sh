#!/bin/bash
# End to end with the real programs on an ipc: bus of its own: the master's
# connection to the drives (docs/FAULTS.md "The master's connection"):
#  - ds402-master killed with SIGKILL during home-all: every drive stops on
#    its own (bring-up made it consume the master's heartbeat, 0x1016:1, and
#    its 0x6007 = 3 quick-stops on the loss, 1 s after the last heartbeat):
#    Switch on disabled, 0x606C = 0,
#    and the emulator's log says why. (The bound, consumer time plus stop
#    ramp, is pinned exactly on virtual time in test_master; here the wait is
#    only bounded.)
#  - a master that ends on purpose hands the drives back: after home-all they
#    stay in Operation enabled;
#  - a second emulator that also serves node 1: scan lists node 1 as answered
#    by two devices and exits 6; home-all fails with exit 6 naming node-ID 1.
#
# Usage: connection_loss.sh DS402_MASTER DS402_DRIVE_EMULATOR ROBOT_TOML
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

master=${1:?usage: connection_loss.sh ds402-master ds402-drive-emulator robot.toml}
emulator=${2:?missing ds402-drive-emulator}
config=${3:?missing robot.toml}
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

"$emulator" --bus ipc:e2e --config "$config" --nodes 1-5 --time-scale 2 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 20 "the emulator's hub socket" test -S "$work/e2e.sock"
wait_for 20 "the drives to power on" grep -q "drive(s) on" "$work/emulator.err"

m() { timeout 60 "$master" --bus ipc:e2e --config "$config" "$@"; }
# u16/i32 of an object by SDO (the drives answer SDO in every NMT state but Stopped).
read_value() { m --json sdo read "$1" "$2" --type "$3" 2> "$work/sdo.err" | jq -e .value; }
count() { grep -c "$1" "$work/emulator.err"; }

# ---- a master that ends on purpose leaves the drives as they are ----------------
m home-all > "$work/home1.out" 2> "$work/home1.err" || fail "home-all exited with $?"
for n in 1 2 3 4 5; do
  sw=$(read_value $n 6041 u16) || fail "node $n: 0x6041 unreadable after home-all"
  [ $((sw & 0x6F)) -eq $((0x27)) ] || fail "node $n: statusword $sw after home-all ended, not Operation enabled"
done
[ "$(count 'heartbeat was lost')" -eq 0 ] || fail "a drive reacted to a master that ended on purpose"

# ---- SIGKILL during homing ------------------------------------------------------------
"$master" --bus ipc:e2e --config "$config" home-all > "$work/home2.out" 2> "$work/home2.err" &
killed=$!
started=$(count 'homing .* -> in progress')
homing() { [ "$(count 'homing .* -> in progress')" -ge $((started + 5)) ]; }
wait_for 30 "all five drives homing" homing
kill -KILL "$killed"
wait "$killed" 2>/dev/null
stopped() { [ "$(count "the master's heartbeat was lost (0x1016): 0x6007 = 3, quick stop")" -ge 5 ]; }
wait_for 10 "every drive's quick stop on the lost heartbeat" stopped
for n in 1 2 3 4 5; do
  at_rest() {
    local sw v
    sw=$(read_value $n 6041 u16) && v=$(read_value $n 606C i32) || return 1
    # Switch on disabled (xxxx xxxx x1xx 0000) and no motion.
    [ $((sw & 0x4F)) -eq $((0x40)) ] && [ "$v" -eq 0 ]
  }
  wait_for 10 "node $n in Switch on disabled with 0x606C = 0" at_rest
done

# ---- two devices as node 1 --------------------------------------------------------------
"$emulator" --bus ipc:e2e --config "$config" --nodes 1 > "$work/twin.out" 2> "$work/twin.err" &
pids+=("$!")
wait_for 20 "the second node 1 to power on" grep -q "drive(s) on" "$work/twin.err"

m scan --nodes 1-5 > "$work/scan.out" 2> "$work/scan.err"
status=$?
[ $status -eq 6 ] || fail "scan with two node-1 devices exited with $status, not 6"
grep -q "^node 1: two devices answer (" "$work/scan.out" || fail "scan does not list node 1 as two devices"
grep -q "^node 2: two devices" "$work/scan.out" && fail "scan lists node 2 as two devices"

m home-all > "$work/home3.out" 2> "$work/home3.err"
status=$?
[ $status -eq 6 ] || fail "home-all with two node-1 devices exited with $status, not 6"
grep -q "two devices answer as node-ID 1 (" "$work/home3.err" || fail "home-all does not name node-ID 1"

echo "ok: a killed master's drives quick-stop, a finished master's stay enabled, two node-1 devices are named"
