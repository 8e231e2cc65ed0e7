#!/bin/bash
# python-can on the ipc: bus through the package in python/ (interface
# "ds402ipc"), with Debian's python3-can and nothing from the network:
#   1. pip installs python/ into a scratch folder (--no-build-isolation --no-deps),
#      so the can.interface entry point is registered as for a user;
#   2. python_can_ipc.py: send / receive both ways (classic, extended, remote, FD),
#      receive timeout, Notifier, the errors for a missing hub and a bad channel;
#   3. python -m can.logger writes a candump -L log of frames ds402-can sends,
#      and `ds402-can play` replays that log onto the bus, where a dump sees them.
#
# Usage: python_can_ipc.sh /path/to/ds402-can /path/to/python/ [python3]
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

tool=${1:?usage: python_can_ipc.sh ds402-can python-dir [python3]}
package=${2:?usage: python_can_ipc.sh ds402-can python-dir [python3]}
python=${3:-/usr/bin/python3}
fail_files="*.out *.err *.log *.txt"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

lines() { [ -f "$2" ] && [ "$(wc -l < "$2")" -ge "$1" ]; }

# ---- 1. install from the checkout, as a user would (lib.sh) -------------------
use_python_can "$python" "$package"

# ---- the hub and a dump -------------------------------------------------------
"$tool" hub ipc:py > "$work/hub.out" 2> "$work/hub.err" &
pids+=("$!")
wait_for 10 "the hub socket" test -S "$work/py.sock"
"$tool" dump ipc:py -L > "$work/dump.txt" 2> "$work/dump.err" &
pids+=("$!")
wait_for 10 "the dump to attach" grep -q "dumping ipc:py" "$work/dump.err"

# ---- 2. the python-can checks -------------------------------------------------
timeout 60 "$python" "$(dirname "${BASH_SOURCE[0]}")/python_can_ipc.py" > "$work/checks.out" 2>&1 \
  || fail "python_can_ipc.py failed"
# What python-can sent is on the bus for everyone: the dump saw a's frames in order.
for line in "ipcpy 000#0105" "ipcpy 12345678#0102" "ipcpy 123#R4" "ipcpy 123##1000102030405060708090A0B" \
            "ipcpy 701#05" "ipcpy 581#4300100092010200"; do
  grep -qF " $line" "$work/dump.txt" || fail "the dump did not see '$line' sent by python-can"
done

# ---- 3. can.logger writes a candump log; ds402-can plays it back --------------
# python -m can.logger, run through runpy for two things only: a background job
# of a script starts with SIGINT ignored and can.logger ends (closing its log) on
# SIGINT alone, so the default handler comes back; and each log line is flushed
# as written, so the test waits for the lines instead of sleeping.
"$python" -u -c 'import runpy, signal, sys
import can.io.canutils as canutils
signal.signal(signal.SIGINT, signal.default_int_handler)
write = canutils.CanutilsLogWriter.on_message_received
def write_and_flush(self, msg):
    write(self, msg)
    self.file.flush()
canutils.CanutilsLogWriter.on_message_received = write_and_flush
sys.argv[0] = "can.logger"
runpy.run_module("can.logger", run_name="__main__")' \
  -i ds402ipc -c ipc:py -f "$work/logger.log" > "$work/logger.out" 2>&1 &
logger=$!
pids+=("$logger")
wait_for 20 "can.logger to connect" grep -q "Connected to" "$work/logger.out"
timeout 10 "$tool" send ipc:py 181#0102 12345678#AABB 123#R2 123##000112233445566778899AABB \
  || fail "ds402-can send to can.logger failed"
wait_for 10 "can.logger's log lines" lines 4 "$work/logger.log"
kill -INT "$logger"
timeout 20 tail --pid="$logger" -f /dev/null || fail "can.logger did not end on SIGINT"
wait "$logger"
[ -s "$work/logger.log" ] || fail "can.logger wrote no log"
# python-can writes a remote frame without its length ("123#R") and adds the direction (" R").
for frame in "181#0102 R" "12345678#AABB R" "123#R R" "123##000112233445566778899AABB R"; do
  grep -qF " ipcpy $frame" "$work/logger.log" || fail "can.logger's log lacks '$frame'"
done

before=$(wc -l < "$work/dump.txt")
timeout 20 "$tool" play "$work/logger.log" ipc:py > "$work/play.out" 2> "$work/play.err" \
  || fail "ds402-can play of can.logger's log failed"
wait_for 10 "the replayed frames" lines $((before + 4)) "$work/dump.txt"
tail -n 4 "$work/dump.txt" | sed 's/^([0-9.]*) //' > "$work/replayed.txt"
printf '%s\n' "ipcpy 181#0102" "ipcpy 12345678#AABB" "ipcpy 123#R" "ipcpy 123##000112233445566778899AABB" \
  | diff - "$work/replayed.txt" > /dev/null || fail "the replayed frames differ: $(cat "$work/replayed.txt")"

cat "$work/checks.out"
echo "PASS"
