#!/bin/sh
# An independent CiA 402 homing master that knows only the standards: it
# speaks CiA 301 SDO expedited transfers and CiA 402 objects as raw frames in
# cansend syntax, and reads the answers from a candump -L log. Nothing of this
# project is used but the two commands it is given, so on vcan0 (inside the
# vcan VM) it is the real can-utils cansend/candump against the drive
# emulator, and on ipc: the same script runs over `ds402-can send/dump`.
#
# For every node it: resets the node (NMT 0x81) and waits for its boot-up
# (0x700+N, data 00); reads 0x1000 (must be 0x00020192, CiA 402 servo drive),
# 0x6502 (bit 5: homing mode supported) and 0x6098 (the method the drive
# holds; not changed: the drive's own configuration decides); writes 0x6060 = 6
# and checks 0x6061 = 6; Shutdown, Switch on, Enable operation (CiA 402
# §10.1.1.1: 0x06, 0x07, 0x0F), each checked in 0x6041. Then it starts homing
# on all nodes at once (controlword 0x1F, the rising edge of bit 4: the
# paper's "all axes together") and polls every statusword until each shows
# homing attained and target reached (bits 12 and 10) or a homing error
# (bit 13). Last it reads 0x6064 and 0x607C of each node, checks that the
# axis stands within its braking distance (0x6099:2, 0x609A) of the home
# offset, and prints a line per node. Exit 0 when every node homed, 1 otherwise.
#
# Usage: independent_master.sh SEND DUMP NODES...
#   SEND  a command that sends one frame given in cansend syntax as its last
#         argument, e.g. "cansend vcan0" or "ds402-can send ipc:x"
#   DUMP  a command that writes the bus to stdout in candump -L format until
#         killed, e.g. "candump -L vcan0" or "ds402-can dump ipc:x -L"
# Environment: HOMING_TIMEOUT (seconds, default 120), WORK (a scratch folder).
# POSIX sh (busybox ash in the VM): no bash features; every wait is a bounded
# poll of a condition.

set -u
[ $# -ge 3 ] || { echo "usage: independent_master.sh SEND DUMP NODE..." >&2; exit 2; }
send=$1
dump=$2
shift 2
nodes=$*
homing_timeout=${HOMING_TIMEOUT:-120}
work=${WORK:-$(mktemp -d)}
log=$work/independent.log

fail() {
  echo "independent master: FAIL: $*" >&2
  [ -n "${dump_pid:-}" ] && kill "$dump_pid" 2>/dev/null
  exit 1
}
now() { date +%s; }

$dump > "$log" 2> "$work/independent-dump.err" &
dump_pid=$!
trap 'kill "$dump_pid" 2>/dev/null' EXIT

# hex2: a node-ID as two upper-case hex digits; cob ID of an SDO request/answer.
hex2() { printf '%02X' "$1"; }
hex3() { printf '%03X' "$1"; }

# line_count: lines of the log so far (answers are searched after it).
line_count() { wc -l < "$log" | tr -d ' '; }

# send_frame FRAME
send_frame() { $send "$1" > /dev/null 2>&1 || fail "sending $1 with '$send' failed"; }

# The dump must be attached before the first request: send a frame no node
# acts on (COB-ID 0x7F0 is reserved in the CiA 301 pre-defined connection
# set) until the dump shows it.
deadline=$(($(now) + 20))
while ! grep -q ' 7F0#' "$log" 2>/dev/null; do
  send_frame 7F0#00
  [ "$(now)" -ge "$deadline" ] && fail "the dump '$dump' shows nothing (is the bus up?)"
  sleep 0.1
done

# sdo NODE REQUEST_DATA: one expedited SDO request; prints the answer's 16 hex
# digits. An abort (0x80) fails with the abort code.
sdo() {
  node=$1
  before=$(line_count)
  send_frame "$(hex3 $((0x600 + node)))#$2"
  answer_id=$(hex3 $((0x580 + node)))
  deadline=$(($(now) + 5))
  while :; do
    answer=$(tail -n +$((before + 1)) "$log" | grep -o " $answer_id#[0-9A-F]*" | head -n 1 | cut -d'#' -f2)
    [ -n "$answer" ] && break
    [ "$(now)" -ge "$deadline" ] && fail "node $node: no SDO answer to $2 within 5 s"
    sleep 0.01
  done
  if [ "$(echo "$answer" | cut -c1-2)" = "80" ]; then
    fail "node $node: SDO request $2 aborted with 0x$(le 8 "$answer" | xargs printf '%08X')"
  fi
  echo "$answer"
}

# le BYTES ANSWER: the little-endian value of the answer's data (bytes 4..),
# BYTES 1, 2 or 4, as an unsigned number.
le() {
  case $1 in
    1) hex=$(echo "$2" | cut -c9-10) ;;
    2) hex=$(echo "$2" | cut -c11-12)$(echo "$2" | cut -c9-10) ;;
    *) hex=$(echo "$2" | cut -c15-16)$(echo "$2" | cut -c13-14)$(echo "$2" | cut -c11-12)$(echo "$2" | cut -c9-10) ;;
  esac
  echo $((0x$hex))
}
signed32() { v=$1; [ "$v" -ge 2147483648 ] && v=$((v - 4294967296)); echo "$v"; }
signed8() { v=$1; [ "$v" -ge 128 ] && v=$((v - 256)); echo "$v"; }

# write_u16 NODE INDEX_LE VALUE: expedited download of 2 bytes (command 0x2B).
write_u16() { sdo "$1" "2B$2$(printf '%02X%02X' $(($3 & 0xFF)) $(($3 >> 8)))0000" > /dev/null; }
statusword() { le 2 "$(sdo "$1" 4041600000000000)"; }

# expect_state NODE MASK VALUE NAME: the statusword matches within 2 s.
expect_state() {
  deadline=$(($(now) + 2))
  while :; do
    sw=$(statusword "$1")
    [ $((sw & $2)) -eq $(($3)) ] && return 0
    [ "$(now)" -ge "$deadline" ] && fail "node $1: statusword $(printf '0x%04X' "$sw") is not $4"
  done
}

# ---- NMT reset node, boot-ups ----------------------------------------------------------
before=$(line_count)
for n in $nodes; do send_frame "000#81$(hex2 "$n")"; done
deadline=$(($(now) + 20))
for n in $nodes; do
  until tail -n +$((before + 1)) "$log" | grep -q " $(hex3 $((0x700 + n)))#00\$"; do
    [ "$(now)" -ge "$deadline" ] && fail "node $n: no boot-up within 20 s of NMT reset node"
    sleep 0.02
  done
done

# ---- identify, configure, enable ----------------------------------------------------
for n in $nodes; do
  device_type=$(le 4 "$(sdo "$n" 4000100000000000)")
  [ "$device_type" -eq $((0x00020192)) ] ||
    fail "node $n: 0x1000 = $(printf '0x%08X' "$device_type"), not a CiA 402 servo drive (0x00020192)"
  modes=$(le 4 "$(sdo "$n" 4002650000000000)")
  [ $((modes & 0x20)) -ne 0 ] || fail "node $n: 0x6502 = $(printf '0x%08X' "$modes") has no homing mode (bit 5)"
  method=$(signed8 "$(le 1 "$(sdo "$n" 4098600000000000)")")
  eval "method_$n=$method"
  sdo "$n" 2F60600006000000 > /dev/null
  display=$(le 1 "$(sdo "$n" 4061600000000000)")
  [ "$display" -eq 6 ] || fail "node $n: 0x6061 = $display after 0x6060 = 6"
  write_u16 "$n" 406000 0x0080   # fault reset (harmless when not in Fault)
  write_u16 "$n" 406000 0x0006
  expect_state "$n" 0x6F 0x21 "Ready to switch on"
  write_u16 "$n" 406000 0x0007
  expect_state "$n" 0x6F 0x23 "Switched on"
  write_u16 "$n" 406000 0x000F
  expect_state "$n" 0x6F 0x27 "Operation enabled"
done

# ---- home all together --------------------------------------------------------------
start=$(now)
for n in $nodes; do write_u16 "$n" 406000 0x001F; done
pending=$nodes
deadline=$((start + homing_timeout))
while [ -n "$pending" ]; do
  still=
  for n in $pending; do
    sw=$(statusword "$n")
    if [ $((sw & 0x2000)) -ne 0 ]; then
      error=$(le 2 "$(sdo "$n" 403F600000000000)")
      fail "node $n: homing error, statusword $(printf '0x%04X' "$sw"), 0x603F = $(printf '0x%04X' "$error")"
    fi
    if [ $((sw & 0x1400)) -eq $((0x1400)) ]; then
      eval "took_$n=$(($(now) - start))"
    else
      still="$still $n"
    fi
  done
  pending=$still
  [ -n "$pending" ] && [ "$(now)" -ge "$deadline" ] &&
    fail "nodes$pending: homing not attained within ${homing_timeout} s"
done

for n in $nodes; do
  write_u16 "$n" 406000 0x000F   # bit 4 back to 0: ready for the next homing
  position=$(signed32 "$(le 4 "$(sdo "$n" 4064600000000000)")")
  offset=$(signed32 "$(le 4 "$(sdo "$n" 407C600000000000)")")
  # The drive stops past the home point by its braking distance from the
  # creep speed 0x6099:2 at 0x609A, plus up to 10 ms of creep before the stop.
  creep=$(le 4 "$(sdo "$n" 4099600200000000)")
  acceleration=$(le 4 "$(sdo "$n" 409A600000000000)")
  bound=$((creep * creep / (2 * acceleration) + creep / 100 + 2))
  overrun=$((position - offset))
  [ "$overrun" -lt 0 ] && overrun=$((-overrun))
  [ "$overrun" -le "$bound" ] ||
    fail "node $n: 0x6064 = $position is $overrun counts from the home offset $offset (braking allows $bound)"
  eval "method=\$method_$n took=\$took_$n"
  echo "node $n: homing attained with method $method in ${took} s; home offset 0x607C = $offset, position 0x6064 = $position"
done
echo "independent master: all of nodes $nodes homed"
