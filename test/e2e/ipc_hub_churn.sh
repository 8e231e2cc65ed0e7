#!/bin/bash
# Issue 20's churn, end to end: a hub (ds402-can hub, limited to 64 clients so
# that most of the churn is refused), the drive emulator on it, ds402-master
# home-all, and a local process that opens and closes 200 connections again
# and again from the master's first frame until well into homing (6 s; the
# homing takes about 7 s at --time-scale 1). home-all must succeed; the hub must
# log the refusals once per burst, not per connection; forwarding between two
# more clients is timed throughout (printed); the hub's peak memory (VmHWM) is
# printed and must stay under 64 MB. The churn runs at nice 10: on two cores a
# process that spins takes a core from the drives and the master whatever the
# hub does; what this test judges is the hub (on main the hub stalls even so:
# a handful of frames forwarded in 6 s, home-all exit 5).
#
# Usage: ipc_hub_churn.sh DS402_CAN DS402_DRIVE_EMULATOR DS402_MASTER ROBOT_TOML PYTHON3
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

# Under a sanitizer the master and the drives run several times slower while
# the churn does not, and the allocator, not the hub, sets the memory: what
# this test pins (home-all within the master's time-outs, the hub's peak) holds
# for the plain build, where it runs. The hub's refusal path runs under the
# sanitizers in test_ipc_access.
if [ -n "${DS402_SANITIZED:-}" ]; then
  echo "skipped: a sanitizer build (${DS402_SANITIZED}); run in the default build"
  exit 77
fi

can=${1:?usage: ipc_hub_churn.sh ds402-can ds402-drive-emulator ds402-master robot.toml python3}
emulator=${2:?missing ds402-drive-emulator}
master=${3:?missing ds402-master}
config=${4:?missing robot.toml}
python=${5:?missing python3}
here=$(dirname "${BASH_SOURCE[0]}")
fail_files="*.out *.err *.json"
. "$here/lib.sh"

"$can" hub ipc:churn --max-clients 64 > "$work/hub.out" 2> "$work/hub.err" &
hub_pid=$!
pids+=("$hub_pid")
wait_for 20 "the hub's socket" test -S "$work/churn.sock"

"$emulator" --bus ipc:churn --config "$config" --nodes 1-5 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 20 "the emulator's drives" grep -q "drive(s) on ipc:churn" "$work/emulator.err"

timeout 120 "$master" --bus ipc:churn --config "$config" --json home-all > "$work/home.json" 2> "$work/home.err" &
master_pid=$!
wait_for 20 "the master's connection" grep -q "client 2 (pid [0-9]*) connected" "$work/hub.err"

nice -n 10 "$python" "$here/ipc_hub_load.py" churn "$work/churn.sock" 6 200 > "$work/churn.out" 2>&1 ||
  fail "forwarding stalled during the churn"
cat "$work/churn.out"

wait "$master_pid"
status=$?
[ $status -eq 0 ] || fail "home-all under connection churn exited with $status"
jq -e '.ok == true and .message == "Home complete"' "$work/home.json" > /dev/null ||
  fail "home-all did not say Home complete"
jq -e '[.axes[] | select(.complete)] | length == 5' "$work/home.json" > /dev/null ||
  fail "not every axis was homed"

# Refusals: one line when the burst starts, summaries at most every 2 s after.
full=$(grep -c "the hub is full (64 clients): refusing new connections" "$work/hub.err")
summaries=$(grep -c "refused .* more connections" "$work/hub.err")
[ "$full" -ge 1 ] || fail "the hub never said it was full"
[ $((full + summaries)) -le 8 ] || fail "the hub logged $full + $summaries refusal lines for one churn"


hwm=$(awk '/^VmHWM:/ {print $2}' "/proc/$hub_pid/status")
echo "hub peak memory under churn: VmHWM $((hwm / 1024)) MB; refusal lines: $full + $summaries"
[ "$hwm" -lt $((64 * 1024)) ] || fail "the hub's peak memory ${hwm} kB is not under 64 MB"
echo "ok: home-all under connection churn"
