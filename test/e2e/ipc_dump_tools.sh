#!/bin/bash
# candump's habits and live Wireshark on the ipc: bus:
#   - `dump URI --pcap -` streams pcap to stdout, one flushed packet per frame:
#     tshark reads it from a pipe while the dump runs and decodes CANopen with
#     -d can.subdissector,canopen (the README's recipe);
#   - candump filters URI,<id>:<mask>,<id>~<mask>,j;
#   - -l writes candump-YYYY-MM-DD_HHMMSS.log in the working folder, -f FILE a
#     named one, both in -L format with nothing on stdout;
#   - -T MSECS ends a dump after that long without a frame;
#   - `play FILE URI` replays a -L log with its timing (-l loops, -t -g fixed gaps);
#     bad input: exit 2, nothing sent.
#
# Usage: ipc_dump_tools.sh /path/to/ds402-can
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

tool=${1:?usage: ipc_dump_tools.sh /path/to/ds402-can}
fail_files="*.out *.err *.txt"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

lines() { [ -f "$2" ] && [ "$(wc -l < "$2")" -ge "$1" ]; }

"$tool" hub ipc:t > "$work/hub.out" 2> "$work/hub.err" &
pids+=("$!")
wait_for 10 "the hub socket" test -S "$work/t.sock"

# ---- dumps: filters, -l, -f, and --pcap - into tshark on a pipe ----------------
"$tool" dump ipc:t,580:780,000:7FF -L > "$work/filtered.txt" 2> "$work/filtered.err" &
pids+=("$!")
"$tool" dump ipc:t,0~700 -L > "$work/inverted.txt" 2> "$work/inverted.err" &
pids+=("$!")
"$tool" dump ipc:t,500:700,00F~00F,j -L > "$work/joined.txt" 2> "$work/joined.err" &
pids+=("$!")
mkdir "$work/cwd"
(cd "$work/cwd" && exec "$tool" dump ipc:t -l) > "$work/l.out" 2> "$work/l.err" &
pids+=("$!")
"$tool" dump ipc:t -f "$work/named.txt" > "$work/f.out" 2> "$work/f.err" &
pids+=("$!")
have_tshark=0
if command -v tshark > /dev/null; then
  have_tshark=1
  # tshark -l prints each packet as it arrives; the dump is still running when it does.
  ( "$tool" dump ipc:t --pcap - 2> "$work/pcap.err" \
      | tshark -l -r - -d can.subdissector,canopen -T fields -e can.id -e canopen.function_code \
        -e canopen.sdo.main_idx -E separator=' ' > "$work/tshark.txt" 2> "$work/tshark.err" ) &
  pids+=("$!")
fi
for f in filtered inverted joined l f; do
  wait_for 10 "the $f dump to attach" grep -q "dumping ipc:t" "$work/$f.err"
done
[ $have_tshark -eq 0 ] || wait_for 10 "the pcap dump to attach" grep -q "dumping ipc:t" "$work/pcap.err"
grep -q "Enabling Logfile 'candump-[0-9]\{4\}-[0-9][0-9]-[0-9][0-9]_[0-9]\{6\}\.log'" "$work/l.err" \
  || fail "-l did not say which file it logs to"

timeout 10 "$tool" send ipc:t 000#0105 581#4300100092010200 701#05 080# 58F#00 181#0102 \
  || fail "send failed"
wait_for 10 "the filtered frames" lines 2 "$work/filtered.txt"
wait_for 10 "the -f log" lines 6 "$work/named.txt"
wait_for 10 "the -l log" test -n "$(ls "$work/cwd")"
logfile=$(ls "$work/cwd"/candump-*.log)
wait_for 10 "the -l log's lines" lines 6 "$logfile"
if [ $have_tshark -eq 1 ]; then
  # While the dump still runs: tshark has seen and decoded every frame.
  wait_for 20 "tshark to decode the live capture" lines 6 "$work/tshark.txt"
fi

strip() { sed 's/^([0-9.]*) //' "$1"; }
[ "$(strip "$work/filtered.txt")" = "ipct 000#0105
ipct 581#4300100092010200
ipct 58F#00" ] || fail "the 580:780,000:7FF dump saw: $(strip "$work/filtered.txt")"
wait_for 10 "the inverted frames" lines 4 "$work/inverted.txt"
[ "$(strip "$work/inverted.txt")" = "ipct 581#4300100092010200
ipct 701#05
ipct 58F#00
ipct 181#0102" ] || fail "the 0~700 dump saw: $(strip "$work/inverted.txt")"
wait_for 10 "the joined frames" lines 1 "$work/joined.txt"
[ "$(strip "$work/joined.txt")" = "ipct 581#4300100092010200" ] \
  || fail "the joined 500:700,00F~00F dump saw: $(strip "$work/joined.txt")"
[ ! -s "$work/l.out" ] && [ ! -s "$work/f.out" ] || fail "-l / -f printed on stdout"
[ "$(strip "$logfile")" = "$(strip "$work/named.txt")" ] || fail "-l and -f logs differ"
[ "$(strip "$work/named.txt" | head -1)" = "ipct 000#0105" ] || fail "the -f log starts wrong"

if [ $have_tshark -eq 1 ]; then
  # can.id, then CANopen's function code and SDO index as Wireshark decodes them.
  # Function codes (CiA 301 §7.3.5): 0 NMT, 11 SDO tx, 14 NMT error control, 1 SYNC/EMCY, 3 TPDO1.
  expected="0 0x00000000
1409 0x0000000b 0x1000
1793 0x0000000e
128 0x00000001
1423 0x0000000b
385 0x00000003"
  decoded=$(sed 's/ *$//' "$work/tshark.txt")
  [ "$decoded" = "$expected" ] || fail "tshark on the pipe decoded: $decoded (expected $expected)"
fi

# ---- -T: end after MSECS without a frame; --timeout and -T together: exit 2 --
start=$SECONDS
timeout 10 "$tool" dump ipc:t -T 300 > /dev/null 2> "$work/T.err" || fail "dump -T 300 did not exit 0"
[ $((SECONDS - start)) -lt 5 ] || fail "dump -T 300 took $((SECONDS - start)) s"
timeout 10 "$tool" dump ipc:t -T 300 --timeout 1 > /dev/null 2> "$work/T2.err"
[ $? -eq 2 ] || fail "-T with --timeout did not exit 2"
timeout 10 "$tool" dump ipc:t,12G:7FF > /dev/null 2> "$work/badfilter.err"
[ $? -eq 2 ] || fail "a bad filter did not exit 2"
grep -q "bad filter '12G:7FF'" "$work/badfilter.err" || fail "the bad filter message does not name it"
timeout 10 "$tool" dump ipc:t --pcap - -L > /dev/null 2> "$work/pcapL.err"
[ $? -eq 2 ] || fail "--pcap - with -L did not exit 2"

# ---- play: the timing of the log, loops, fixed gaps; bad logs send nothing -----
printf '%s\n' "(1000.000000) can0 123#01" "(1000.200000) can0 123#02" "(1000.400000) vcan1 12345678#03" \
  > "$work/timed.log"
before=$(wc -l < "$work/named.txt")
start_ns=$(date +%s%N)
timeout 20 "$tool" play "$work/timed.log" ipc:t -l 2 > "$work/play.out" 2> "$work/play.err" \
  || fail "play -l 2 failed"
elapsed_ms=$(( ($(date +%s%N) - start_ns) / 1000000 ))
wait_for 10 "the played frames" lines $((before + 6)) "$work/named.txt"
tail -n 6 "$work/named.txt" > "$work/played.txt"
[ "$(strip "$work/played.txt")" = "ipct 123#01
ipct 123#02
ipct 12345678#03
ipct 123#01
ipct 123#02
ipct 12345678#03" ] || fail "play -l 2 sent: $(strip "$work/played.txt")"
# Two passes of 0.4 s each: at least 0.8 s, since no frame leaves before its time
# after the pass's start. On the bus the log's 0.2 s gap shows, less what the
# first frame was late (a frame is never early, it may be late): 0.1-0.4 s.
[ "$elapsed_ms" -ge 800 ] || fail "play -l 2 of a 0.4 s log took only $elapsed_ms ms"
times=($(sed 's/^(\([0-9]*\)\.\([0-9]*\)).*/\1\2/' "$work/played.txt"))
gap_us=$(( times[1] - times[0] ))
[ "$gap_us" -ge 100000 ] && [ "$gap_us" -lt 400000 ] || fail "the first gap on the bus is $gap_us us, the log's is 200000"

before=$(wc -l < "$work/named.txt")
timeout 20 "$tool" play "$work/timed.log" ipc:t -t -g 0 -v > "$work/playt.out" 2> "$work/playt.err" \
  || fail "play -t -g 0 failed"
[ "$(wc -l < "$work/playt.out")" -eq 3 ] || fail "play -v did not print the 3 frames"
wait_for 10 "the -t frames" lines $((before + 3)) "$work/named.txt"
# -t: the log's 0.2 s gaps are ignored; on the bus the three frames are back to back.
times=($(tail -n 3 "$work/named.txt" | sed 's/^(\([0-9]*\)\.\([0-9]*\)).*/\1\2/'))
span_us=$(( times[2] - times[0] ))
[ "$span_us" -lt 200000 ] || fail "play -t -g 0 spread the frames over $span_us us: it kept the log's timing"

printf '%s\n' "(1.000000) can0 123#01" "(2.000000) can0 123#0" > "$work/bad.log"
before=$(wc -l < "$work/named.txt")
timeout 10 "$tool" play "$work/bad.log" ipc:t 2> "$work/badplay.err"
[ $? -eq 2 ] || fail "a bad log did not exit 2"
grep -q "line 2:" "$work/badplay.err" || fail "the bad log's message does not name line 2"
timeout 10 "$tool" play "$work/timed.log" ipc:t -l x 2> "$work/badloop.err"
[ $? -eq 2 ] || fail "play -l x did not exit 2"
timeout 10 "$tool" play "$work/missing.log" ipc:t 2> "$work/missing.err"
[ $? -eq 1 ] || fail "a missing log did not exit 1"
# Nothing of the bad log reached the bus: a marker sent now is the next line.
timeout 10 "$tool" send ipc:t 7FF#AA || fail "marker send failed"
wait_for 10 "the marker" lines $((before + 1)) "$work/named.txt"
[ "$(tail -n 1 "$work/named.txt" | sed 's/^([0-9.]*) //')" = "ipct 7FF#AA" ] \
  || fail "a frame of the bad log reached the bus"
echo "PASS"
