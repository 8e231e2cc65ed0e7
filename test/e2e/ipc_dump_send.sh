#!/bin/bash
# End to end over the ipc: bus with real processes: a hub (ds402-can hub), two
# senders (ds402-can send, one after the other) and two dumps: one writing
# candump's -L log and a pcap and ending by itself after -n frames, one printing
# the default columns with --decode and a pcap, ended by SIGTERM. Checks the
# text byte for byte, the pcap's bytes, that can-utils' log2asc reads the log,
# and that tshark decodes the pcap (each when the tool is installed).
#
# Usage: ipc_dump_send.sh /path/to/ds402-can
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

tool=${1:?usage: ipc_dump_send.sh /path/to/ds402-can}
fail_files="*.out *.err *.log *.txt"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

lines() { [ -f "$2" ] && [ "$(wc -l < "$2")" -ge "$1" ]; }

# ---- the hub ------------------------------------------------------------------
"$tool" hub ipc:e2e > "$work/hub.out" 2> "$work/hub.err" &
hub=$!
pids+=("$hub")
wait_for 10 "the hub socket" test -S "$work/e2e.sock"
grep -q "listening on $work/e2e.sock (ipc:e2e)" "$work/hub.out" || fail "hub did not say where it listens"

# ---- two dumps ----------------------------------------------------------------
"$tool" dump ipc:e2e -L --pcap "$work/dump.pcap" -n 6 --timeout 20 > "$work/dump.log" 2> "$work/dump.err" &
dump=$!
pids+=("$dump")
"$tool" dump ipc:e2e --decode --pcap "$work/term.pcap" > "$work/columns.txt" 2> "$work/columns.err" &
columns=$!
pids+=("$columns")
wait_for 10 "the -L dump to attach" grep -q "dumping ipc:e2e" "$work/dump.err"
wait_for 10 "the columns dump to attach" grep -q "dumping ipc:e2e" "$work/columns.err"

# ---- two senders, the second once the first one's frames are on the bus ------
timeout 10 "$tool" send ipc:e2e 000#0105 605#4041600000000000 123#R4 || fail "first send failed"
wait_for 10 "the first sender's frames" lines 3 "$work/dump.log"
timeout 10 "$tool" send ipc:e2e 123##1DEADBEEF0011223344556677 12345678#0102 585#4B41600037060000 \
  || fail "second send failed"

# Bad input is refused with the documented exit codes, and sends nothing.
timeout 10 "$tool" send ipc:e2e 123#00 123#DEADBEE 2> "$work/bad.err"
[ $? -eq 2 ] || fail "a bad frame did not exit with 2"
grep -q "half a byte" "$work/bad.err" || fail "a bad frame's message does not say what is wrong"
timeout 10 "$tool" send ipc:no-such-hub 123#00 2> "$work/nohub.err"
[ $? -eq 3 ] || fail "a missing hub did not exit with 3"
grep -q 'ds402-can hub ipc:no-such-hub' "$work/nohub.err" || fail "a missing hub's message does not say how to start one"

# ---- the -L dump ends by itself after 6 frames --------------------------------
timeout 20 tail --pid="$dump" -f /dev/null || fail "the -L dump did not end after 6 frames"
wait "$dump"
[ $? -eq 0 ] || fail "the -L dump exited non-zero"

expected_log="ipce2e 000#0105
ipce2e 605#4041600000000000
ipce2e 123#R4
ipce2e 123##1DEADBEEF0011223344556677
ipce2e 12345678#0102
ipce2e 585#4B41600037060000"
grep -Eqv '^\([0-9]{10}\.[0-9]{6}\) ' "$work/dump.log" && fail "a -L line lacks candump's (seconds.microseconds) time"
[ "$(cut -d' ' -f2- "$work/dump.log")" = "$expected_log" ] || fail "the -L log is not the frames sent"

# ---- the columns dump ends on SIGTERM with its pcap complete ------------------
wait_for 10 "the columns dump's 6 lines" lines 6 "$work/columns.txt"
kill -TERM "$columns"
timeout 10 tail --pid="$columns" -f /dev/null || fail "the columns dump did not end on SIGTERM"
wait "$columns"
[ $? -eq 0 ] || fail "the columns dump exited non-zero on SIGTERM"

expected_columns="  ipce2e  000   [2]  01 05                     NMT start -> node 5
  ipce2e  605   [8]  40 41 60 00 00 00 00 00   SDO client->5 initiate upload 6041:00
  ipce2e  123   [4]  remote request            123: no CANopen object in the pre-defined set
  ipce2e  123  [12]  DE AD BE EF 00 11 22 33 44 55 66 77   CAN FD frame (not CANopen CC)
  ipce2e  12345678   [2]  01 02
  ipce2e       585   [8]  4B 41 60 00 37 06 00 00   SDO 5->client initiate upload response 6041:00 expedited 2 bytes: 37 06 (= 1591)"
[ "$(cat "$work/columns.txt")" = "$expected_columns" ] || {
  diff <(echo "$expected_columns") "$work/columns.txt" >&2
  fail "the default columns are not candump's"
}

# ---- pcap files: header, sizes, first record -----------------------------------
# 24-byte header + 5 classic records (16 + 16) + 1 FD record (16 + 72).
for pcap in dump.pcap term.pcap; do
  size=$(stat -c %s "$work/$pcap")
  [ "$size" -eq 272 ] || fail "$pcap is $size bytes, 272 expected"
  header=$(od -An -tx1 -N24 "$work/$pcap" | tr -d ' \n')
  [ "$header" = "d4c3b2a102000400000000000000000000000400e3000000" ] || fail "$pcap header is $header"
  # first record's frame: id 0x000 big-endian, length 2, data 01 05
  first=$(od -An -tx1 -j40 -N16 "$work/$pcap" | tr -d ' \n')
  [ "$first" = "00000000020000000105000000000000" ] || fail "$pcap first frame is $first"
done

# ---- can-utils reads the log ----------------------------------------------------
if command -v log2asc > /dev/null; then
  n=$(log2asc -I "$work/dump.log" ipce2e | grep -c ' Rx ')
  [ "$n" -eq 6 ] || fail "log2asc read $n of the 6 frames"
else
  echo "log2asc not installed: skipping the can-utils check"
fi

# ---- Wireshark decodes the pcap --------------------------------------------------
if command -v tshark > /dev/null; then
  decoded=$(tshark -r "$work/dump.pcap" -T fields -e can.id -e can.len -e can.flags.xtd \
    -e can.flags.rtr -E separator=' ' 2> "$work/tshark.err")
  expected_decode="0 2 0 0
1541 8 0 0
291 4 0 1
291 12 0 
305419896 2 1 0
1413 8 0 0"
  [ "$decoded" = "$expected_decode" ] || {
    diff <(echo "$expected_decode") <(echo "$decoded") >&2
    fail "tshark decodes the pcap differently"
  }
  tshark -r "$work/dump.pcap" 2> /dev/null | grep -q "CANFD" || fail "tshark does not see the CAN FD frame as CAN FD"
else
  echo "tshark not installed: skipping the Wireshark check"
fi

# ---- the hub ends on SIGINT and removes its socket ------------------------------
kill -INT "$hub"
timeout 10 tail --pid="$hub" -f /dev/null || fail "the hub did not end on SIGINT"
wait "$hub"
[ $? -eq 0 ] || fail "the hub exited non-zero on SIGINT"
[ -e "$work/e2e.sock" ] && fail "the hub left its socket behind"
pids=()
echo "ipc_dump_send: all checks passed"
