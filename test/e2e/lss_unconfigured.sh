#!/bin/bash
# End to end, CiA 305 LSS with the real programs on an ipc: bus of their own:
# ds402-drive-emulator --unconfigured starts five drives without a node-ID
# (silent: `ds402-master scan` finds no node); `ds402-master lss scan` finds
# each by fastscan and gives it its axis's node-ID (by serial_number); then
# home-all homes all five. A configuration whose axes one device could match
# is refused (exit 2), and an emulator given two axes of one serial number too.
#
# Usage: lss_unconfigured.sh DS402_MASTER DS402_DRIVE_EMULATOR ROBOT_TOML
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

master=${1:?usage: lss_unconfigured.sh ds402-master ds402-drive-emulator robot.toml}
emulator=${2:?missing ds402-drive-emulator}
config=${3:?missing robot.toml}
fail_files="*.out *.err *.json"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

json_true() { jq -e "$1" "$2" > /dev/null || fail "$2: expected $1"; }

"$emulator" --bus ipc:lss --config "$config" --nodes 1-5 --unconfigured > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 20 "the five unconfigured drives" grep -q "5 drive(s) on ipc:lss waiting for a node-ID" "$work/emulator.err"
m() { timeout 120 "$master" --bus ipc:lss --config "$config" "$@"; }

# Without node-IDs the drives say nothing: no node answers a scan.
m --json scan > "$work/scan-before.json" 2> "$work/scan-before.err"
json_true '.nodes | length == 0' "$work/scan-before.json"

# 40 ms per fastscan step: 133 steps per drive, about 27 s for five.
m --json lss scan --timeout-ms 40 > "$work/lss.json" 2> "$work/lss.err" || fail "lss scan exited with $?"
json_true '.ok == true and (.configured | length) == 5' "$work/lss.json"
json_true '[.configured[] | select(.address.serial_number == .node)] | length == 5' "$work/lss.json"

m --json home-all > "$work/home.json" 2> "$work/home.err" || fail "home-all after LSS exited with $?"
json_true '.ok == true and ([.axes[] | select(.complete)] | length) == 5' "$work/home.json"

# A second scan finds nobody, and says so.
m --json lss scan --timeout-ms 40 > "$work/lss-again.json" 2> "$work/lss-again.err" || fail "the second lss scan exited with $?"
json_true '.ok == true and (.configured | length) == 0' "$work/lss-again.json"

# Refusals: two axes one device could match; an emulator with two axes of one serial number.
sed 's/^serial_number = 2 /serial_number = 1 /' "$config" > "$work/twins.toml"
timeout 20 "$master" --bus ipc:lss --config "$work/twins.toml" lss scan > "$work/twins.out" 2> "$work/twins.err"
[ $? -eq 2 ] || fail "two axes of one serial number did not exit 2"
grep -q "axes x and y could have the same LSS address" "$work/twins.err" || fail "the refusal does not name both axes"
timeout 20 "$emulator" --bus ipc:lss2 --config "$work/twins.toml" --unconfigured > "$work/twins-emu.out" 2> "$work/twins-emu.err"
[ $? -eq 2 ] || fail "the emulator with two axes of one serial number did not exit 2"
grep -q "two axes have the serial number 1" "$work/twins-emu.err" || fail "the emulator does not say why"

echo "ok: five unconfigured drives given node-IDs by LSS fastscan, then homed; ambiguous serial numbers refused"
