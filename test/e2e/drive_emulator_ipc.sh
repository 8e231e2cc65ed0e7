#!/bin/bash
# End to end: the real ds402-drive-emulator on an ipc: bus that it serves
# itself (own DS402_IPC_DIR), and a master that knows nothing of this project:
# plain CANopen frames through `ds402-can send`, answers read from a
# `ds402-can dump -L`. The master resets all nodes and sees the five boot-ups,
# reads 0x1000 of node 1, then homes node 1 by SDO writes only (mode 6,
# method 3, the state machine, the start edge 0x1F) and polls the statusword
# until homing attained + target reached, and reads 0x6064 near 0x607C.
# Also: a bad configuration exits 2 naming file, line and key; a bus that
# cannot be opened exits 3; SIGTERM ends the emulator cleanly with 0.
#
# Usage: drive_emulator_ipc.sh /path/to/ds402-drive-emulator /path/to/ds402-can /path/to/robot.toml
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

emulator=${1:?usage: drive_emulator_ipc.sh EMULATOR DS402-CAN ROBOT.TOML}
can=${2:?usage: drive_emulator_ipc.sh EMULATOR DS402-CAN ROBOT.TOML}
config=${3:?usage: drive_emulator_ipc.sh EMULATOR DS402-CAN ROBOT.TOML}
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
log=$work/dump.log

count() { [ "$(grep -Ec "$1" "$log")" -ge "$2" ]; }

# sdo REQUEST EXPECTED_PREFIX: sends one SDO request to node 1 and prints the
# data of node 1's next answer (0x581), which must start with EXPECTED_PREFIX.
sdo() {
  local before answer deadline
  before=$(wc -l < "$log")
  timeout 10 "$can" send ipc:e2e "$1" || fail "sending $1 failed"
  deadline=$((SECONDS + 10))
  while :; do
    answer=$(tail -n +$((before + 1)) "$log" | grep -Eo ' 581#[0-9A-F]+' | head -n 1 | cut -d'#' -f2)
    [ -n "$answer" ] && break
    [ "$SECONDS" -ge "$deadline" ] && fail "no SDO answer to $1"
    sleep 0.01
  done
  case $answer in
    "$2"*) echo "$answer" ;;
    *) fail "SDO request $1 answered $answer, expected $2..." ;;
  esac
}

# le BYTES...: the little-endian hex bytes of an answer's data as a number.
le_u16() { echo $((16#${1:10:2}${1:8:2})); }
le_i32() {
  local v=$((16#${1:14:2}${1:12:2}${1:10:2}${1:8:2}))
  [ "$v" -ge 2147483648 ] && v=$((v - 4294967296))
  echo "$v"
}

# ---- bad input: configuration (2), bus (3) ------------------------------------------
printf '[[axis]]\nnode = 1\n[axis.home_switch]\ntype = "reed"\n' > "$work/bad.toml"
timeout 20 "$emulator" --config "$work/bad.toml" --bus ipc:bad 2> "$work/bad.err"
[ $? -eq 2 ] || fail "a bad configuration did not exit with 2"
grep -q "bad.toml:4: axis\[0\].home_switch.type: \"reed\" is not allowed; allowed: micro_switch" "$work/bad.err" ||
  fail "a bad configuration's message does not name file, line, key and the allowed values"
timeout 20 "$emulator" --config "$config" --nodes 1-200 --bus ipc:bad 2> "$work/nodes.err"
[ $? -eq 2 ] || fail "a bad --nodes did not exit with 2"
timeout 20 "$emulator" --config "$config" --bus socketcan:nosuchcan9 2> "$work/nocan.err"
[ $? -eq 3 ] || fail "an unavailable SocketCAN interface did not exit with 3"
grep -q "ipc:" "$work/nocan.err" || fail "the SocketCAN error does not name the ipc: alternative"
timeout 20 "$emulator" --config "$config" --bus ipc:/proc/ds402-no/bus.sock 2> "$work/nohub.err"
[ $? -eq 3 ] || fail "a hub that cannot be served did not exit with 3"

# ---- the emulator serves the hub ----------------------------------------------------
"$emulator" --bus ipc:e2e --nodes 1-5 --config "$config" --seed 7 --time-scale 10 --log-level info \
  > "$work/emulator.out" 2> "$work/emulator.err" &
emu=$!
pids+=("$emu")
wait_for 20 "the hub socket" test -S "$work/e2e.sock"
wait_for 20 "five drives up" grep -q "5 drive(s) on ipc:e2e" "$work/emulator.err"

"$can" dump ipc:e2e -L > "$log" 2> "$work/dump.err" &
dump=$!
pids+=("$dump")
wait_for 10 "the dump to attach" grep -q "dumping ipc:e2e" "$work/dump.err"

# ---- NMT reset all: five boot-ups ---------------------------------------------------
timeout 10 "$can" send ipc:e2e 000#8100 || fail "sending NMT reset node failed"
wait_for 10 "the five boot-ups" count ' 70[1-5]#00$' 5
for n in 1 2 3 4 5; do
  grep -q " 70$n#00$" "$log" || fail "no boot-up of node $n"
done

# ---- 0x1000 of node 1 ---------------------------------------------------------------
answer=$(sdo 601#4000100000000000 43001000) || exit 1
[ "$answer" = "4300100092010200" ] || fail "0x1000 of node 1 reads $answer, expected 0x00020192"

# ---- homing node 1 by SDO writes only ------------------------------------------------
sdo 601#2F60600006000000 60606000 > /dev/null || exit 1   # 0x6060 modes of operation = 6 homing
sdo 601#2F98600003000000 60986000 > /dev/null || exit 1   # 0x6098 homing method = 3
sdo 601#237C600000000000 607C6000 > /dev/null || exit 1   # 0x607C home offset = 0
sdo 601#2B40600006000000 60406000 > /dev/null || exit 1   # controlword: shutdown
sdo 601#2B40600007000000 60406000 > /dev/null || exit 1   # switch on
sdo 601#2B4060000F000000 60406000 > /dev/null || exit 1   # enable operation
sw=$(le_u16 "$(sdo 601#4041600000000000 4B416000)") || exit 1
[ $((sw & 0x6F)) -eq $((0x27)) ] || fail "statusword 0x$(printf %04X "$sw") is not Operation enabled"
sdo 601#2B4060001F000000 60406000 > /dev/null || exit 1   # start homing (bit 4)

deadline=$((SECONDS + 60))
while :; do
  sw=$(le_u16 "$(sdo 601#4041600000000000 4B416000)") || exit 1
  [ $((sw & 0x2000)) -ne 0 ] && fail "homing error: statusword 0x$(printf %04X "$sw")"
  [ $((sw & 0x1400)) -eq $((0x1400)) ] && break
  [ "$SECONDS" -ge "$deadline" ] && fail "homing not attained in 60 s: statusword 0x$(printf %04X "$sw")"
done
position=$(le_i32 "$(sdo 601#4064600000000000 43646000)") || exit 1
# The home point reads 0x607C = 0; the axis stopped past it by the braking
# distance from 0x6099:2 (4000 counts/s at 400000 counts/s^2: 20 counts) plus
# a control cycle; method 3 ends moving negative.
[ "$position" -le 0 ] && [ "$position" -ge -40 ] || fail "0x6064 after homing is $position, expected -40..0"
grep -q "homing completed" "$work/emulator.err" || fail "the emulator did not log the homing"
grep -q "CiA 402 state Switched on -> Operation enabled" "$work/emulator.err" ||
  grep -qi "operation enabled" "$work/emulator.err" || fail "the emulator did not log the CiA 402 state changes"

# ---- SIGTERM ends it cleanly ---------------------------------------------------------
kill -TERM "$emu"
timeout 20 tail --pid="$emu" -f /dev/null || fail "the emulator did not end on SIGTERM"
wait "$emu"
[ $? -eq 0 ] || fail "the emulator exited non-zero on SIGTERM"
grep -q "stopped" "$work/emulator.err" || fail "the emulator did not say it stopped"
echo "ok: boot-ups of nodes 1-5, 0x1000 = 0x00020192, node 1 homed by SDO (0x6064 = $position)"
