#!/usr/bin/env bash
# CI: an independent CiA 402 master homes all five emulated drives over real
# SocketCAN. Inside the vcan VM (../shared/tools/vcan-vm/run-in-vcan-vm)
# ds402-drive-emulator serves nodes 1-5 on vcan0 and test/e2e/independent_master.sh,
# a busybox sh script that knows only CiA 301/402, drives them with the real
# can-utils cansend and reads the answers from the real candump: nothing of
# this project is on the master side.
#
# Usage: .ci/vcan-independent-master.sh [BUILD_DIR]   (default build/default)
# Exit status: the script's (0 all homed, 1 not); 124/125 when the VM fails.
set -euo pipefail

. "$(dirname "$0")/lib.sh"
vcan_init vcan-independent-master "$@"
emulator="$build/drive_emulator/ds402-drive-emulator"
master="$root/test/e2e/independent_master.sh"
config="$root/examples/robot.toml"
vcan_require "$emulator" /usr/bin/candump /usr/bin/cansend

# Runs under busybox sh in the guest.
guest_script='
emulator=$1 master=$2 config=$3
"$emulator" --bus vcan0 --config "$config" --nodes 1-5 --log-level warn > /tmp/emulator.log 2>&1 &
drives=$!
WORK=/tmp HOMING_TIMEOUT=200 sh "$master" "cansend vcan0" "candump -L vcan0" 1 2 3 4 5
status=$?
kill $drives; wait $drives
[ $status -eq 0 ] || sed "s/^/emulator: /" /tmp/emulator.log
exit $status
'
"$vm" --timeout 300 --copy "$emulator" --copy "$master" --copy "$config" \
  --copy /usr/bin/candump --copy /usr/bin/cansend \
  -- sh -c "$guest_script" "vcan-independent-master" "$emulator" "$master" "$config"
