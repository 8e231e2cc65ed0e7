#!/bin/bash
# `ds402-can socketcand ipc:NAME --listen 127.0.0.1:0` in front of the five
# emulated drives; python-can's unchanged interface='socketcand' reads 0x1000 of
# node 1 by SDO through it (socketcand_bridge.py); a dump on the ipc: side sees
# the client's frames; SIGTERM ends the bridge with exit 0; bad --listen exits 2.
#
# Usage: socketcand_bridge.sh ds402-can ds402-drive-emulator robot.toml [python3]
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

tool=${1:?usage: socketcand_bridge.sh ds402-can ds402-drive-emulator robot.toml [python3]}
emulator=${2:?usage: socketcand_bridge.sh ds402-can ds402-drive-emulator robot.toml [python3]}
config=${3:?usage: socketcand_bridge.sh ds402-can ds402-drive-emulator robot.toml [python3]}
python=${4:-/usr/bin/python3}
fail_files="*.out *.err *.txt"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

"$python" -c 'import can.interfaces.socketcand' 2>/dev/null \
  || { echo "SKIP: $python has no python-can with socketcand (apt-get install python3-can)"; exit 77; }

timeout 10 "$tool" socketcand ipc:sc --listen 127.0.0.1 > /dev/null 2> "$work/listen.err"
[ $? -eq 2 ] || fail "a --listen without a port did not exit 2"
grep -q "is not HOST:PORT" "$work/listen.err" || fail "the bad --listen message says nothing"

"$emulator" --config "$config" --bus ipc:sc --nodes 1-5 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 30 "the emulator's hub" test -S "$work/sc.sock"
"$tool" dump ipc:sc,600:780 -L > "$work/dump.txt" 2> "$work/dump.err" &
pids+=("$!")
wait_for 10 "the dump to attach" grep -q "dumping ipc:sc" "$work/dump.err"

"$tool" socketcand ipc:sc --listen 127.0.0.1:0 > "$work/bridge.out" 2> "$work/bridge.err" &
bridge=$!
pids+=("$bridge")
wait_for 10 "the bridge to listen" grep -q "on 127.0.0.1:[0-9]" "$work/bridge.out"
port=$(sed -n 's/.* on 127\.0\.0\.1:\([0-9]*\)$/\1/p' "$work/bridge.out")
name=$(sed -n "s/.* as bus '\([^']*\)' .*/\1/p" "$work/bridge.out")
[ "$name" = "ipcsc" ] || fail "the bridge serves bus '$name', not ipcsc"

timeout 60 "$python" "$(dirname "${BASH_SOURCE[0]}")/socketcand_bridge.py" "$port" "$name" > "$work/checks.txt" 2>&1 \
  || fail "socketcand_bridge.py failed"
grep -q " ipcsc 601#4000100000000000$" "$work/dump.txt" || fail "the ipc: side did not see the client's SDO request"

kill -TERM "$bridge"
wait "$bridge"
[ $? -eq 0 ] || fail "the bridge did not exit 0 on SIGTERM"
grep -q "stopped: 3 clients" "$work/bridge.err" || fail "the bridge did not count its 3 clients"
cat "$work/checks.txt"
echo "PASS"
