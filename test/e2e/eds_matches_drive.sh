#!/bin/bash
# The emulator's EDS is its power-on dictionary: `ds402-drive-emulator
# --write-eds FILE --node 3` writes and exits 0 (a bad path exits 2 with a
# message); then the emulator runs on ipc: and eds_matches_drive.py resets node
# 3 and compares every compared entry's DefaultValue with an SDO upload.
#
# Usage: eds_matches_drive.sh ds402-drive-emulator robot.toml python-dir [python3]
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

emulator=${1:?usage: eds_matches_drive.sh ds402-drive-emulator robot.toml python-dir [python3]}
config=${2:?usage: eds_matches_drive.sh ds402-drive-emulator robot.toml python-dir [python3]}
package=${3:?usage: eds_matches_drive.sh ds402-drive-emulator robot.toml python-dir [python3]}
python=${4:-/usr/bin/python3}
fail_files="*.out *.err"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

use_python_can "$python" "$package"

# ---- --write-eds writes and exits, no bus needed ------------------------------
timeout 30 "$emulator" --config "$config" --write-eds "$work/node3.eds" --node 3 --log-level warn \
  > "$work/eds.out" 2> "$work/eds.err" || fail "--write-eds did not exit 0"
grep -q '^\[1A00sub0\]' "$work/node3.eds" || fail "the EDS has no 0x1A00"
grep -q 'DefaultValue=\$NODEID+0x180' "$work/node3.eds" || fail "TPDO1's COB-ID is not \$NODEID+0x180"
[ ! -e "$work/ds402.sock" ] || fail "--write-eds served a bus"

timeout 30 "$emulator" --config "$config" --write-eds "$work/no/such/dir/x.eds" > /dev/null 2> "$work/bad.err"
[ $? -eq 2 ] || fail "an unwritable --write-eds path did not exit 2"
grep -q "give a writable path to --write-eds" "$work/bad.err" || fail "the bad path message says nothing"
timeout 30 "$emulator" --config "$config" --node 3 > /dev/null 2> "$work/node.err"
[ $? -eq 2 ] || fail "--node without --write-eds did not exit 2"
timeout 30 "$emulator" --config "$config" --write-eds "$work/x.eds" --node 200 > /dev/null 2> "$work/node200.err"
[ $? -eq 2 ] || fail "--node 200 did not exit 2"
grep -q "not a node-ID" "$work/node200.err" || fail "--node 200's message says nothing"

# ---- the drive, and every entry by SDO ----------------------------------------
"$emulator" --config "$config" --bus ipc:eds --nodes 1-5 > "$work/emulator.out" 2> "$work/emulator.err" &
pids+=("$!")
wait_for 30 "the emulator's hub" test -S "$work/eds.sock"
timeout 120 "$python" "$(dirname "${BASH_SOURCE[0]}")/eds_matches_drive.py" "$work/node3.eds" 3 ipc:eds \
  > "$work/compare.out" 2>&1 || fail "the EDS and the drive differ"
cat "$work/compare.out"
echo "PASS"
