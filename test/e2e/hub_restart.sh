#!/bin/bash
# End to end: the ipc: hub restarts during a long master command (issue 20,
# item 5). A standalone hub (ds402-can hub), the drive emulator and
# ds402-master home-all attached to it; the hub is stopped while all five
# drives home and a new one is started on the same path. Both programs
# reconnect (50 ms, doubling to 2 s); the drives keep their state meanwhile.
#  - 0x6007 = 0 (no action on connection loss): the drives home on, the master
#    starts them again (NMT) after the reconnect and home-all completes, exit 0;
#  - 0x6007 = 3 (the default, quick stop): the drives stop, and home-all fails
#    after the reconnect naming the outage: exit 3, "the bus went away for".
#
# Usage: hub_restart.sh DS402_MASTER DS402_DRIVE_EMULATOR DS402_CAN ROBOT_TOML
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

master=${1:?usage: hub_restart.sh ds402-master ds402-drive-emulator ds402-can robot.toml}
emulator=${2:?missing ds402-drive-emulator}
can=${3:?missing ds402-can}
config=${4:?missing robot.toml}
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

hub_no=0
start_hub() {
  hub_no=$((hub_no + 1))
  "$can" hub ipc:r > "$work/hub$hub_no.out" 2> "$work/hub$hub_no.err" &
  hub=$!
  pids+=("$hub")
  wait_for 10 "hub $hub_no's socket" test -S "$work/r.sock"
}
start_hub
"$emulator" --bus ipc:r --config "$config" --nodes 1-5 --time-scale 2 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 20 "the drives to power on" grep -q "drive(s) on" "$work/emulator.err"

m() { timeout 60 "$master" --bus ipc:r --config "$config" "$@"; }
count() { grep -c "$1" "$2"; }

# home_all_across_restart N: home-all, the hub restarted while all five drives home; sets $status.
home_all_across_restart() {
  local run=$1 before
  before=$(count 'homing .* -> in progress' "$work/emulator.err")
  "$master" --bus ipc:r --config "$config" home-all > "$work/home$run.out" 2> "$work/home$run.err" &
  local master_pid=$!
  homing() { [ "$(count 'homing .* -> in progress' "$work/emulator.err")" -ge $((before + 5)) ]; }
  wait_for 30 "all five drives homing (run $run)" homing
  local lost_before
  lost_before=$(count 'the bus went away' "$work/emulator.err")
  kill -TERM "$hub"
  wait "$hub" 2>/dev/null
  drives_saw() { [ "$(count 'the bus went away' "$work/emulator.err")" -gt "$lost_before" ]; }
  wait_for 10 "the drives to see the hub go (run $run)" drives_saw
  wait_for 10 "the master to see the hub go (run $run)" grep -q "the bus went away" "$work/home$run.err"
  start_hub
  local deadline=$((SECONDS + 90))
  while kill -0 "$master_pid" 2>/dev/null; do
    [ "$SECONDS" -ge "$deadline" ] && fail "home-all (run $run) did not end after the hub came back"
    sleep 0.05
  done
  wait "$master_pid"
  status=$?
  grep -q "the bus is back after" "$work/home$run.err" || fail "the master (run $run) did not say the bus came back"
}

# ---- 0x6007 = 0: the drives home on; home-all completes -------------------------
for n in 1 2 3 4 5; do m sdo write $n 6007 0 --type i16 > /dev/null 2>> "$work/sdo.err" || fail "0x6007 of node $n"; done
home_all_across_restart 1
[ $status -eq 0 ] || fail "home-all across a hub restart (0x6007 = 0) exited with $status"
grep -q "Home complete (5 axes" "$work/home1.out" || fail "home-all across the restart did not complete all five axes"
# The emulator's nodes share one connection (SharedBus): it reconnects once, and every drive sees its link come back.
[ "$(count 'reconnected after' "$work/emulator.err")" -ge 1 ] || fail "the emulator did not reconnect"
[ "$(count 'the bus is back' "$work/emulator.err")" -ge 5 ] || fail "not every drive saw the bus come back"

# ---- 0x6007 = 3: the drives quick-stop; home-all says the bus went away ------------
for n in 1 2 3 4 5; do m sdo write $n 6007 3 --type i16 > /dev/null 2>> "$work/sdo.err" || fail "0x6007 of node $n"; done
home_all_across_restart 2
[ $status -eq 3 ] || fail "home-all across a hub restart (0x6007 = 3) exited with $status, not 3"
grep -q "the bus went away for" "$work/home2.err" || fail "home-all does not name the outage"

# The drives are still there and answer on the new hub.
m status > "$work/status.out" 2> "$work/status.err" || fail "status after the restarts failed"
echo "ok: home-all survives a hub restart with 0x6007 = 0 and fails with exit 3 naming it with 0x6007 = 3"
