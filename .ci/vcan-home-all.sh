#!/usr/bin/env bash
# CI: the paper's F8 over real SocketCAN. Inside the vcan VM
# (../shared/tools/vcan-vm/run-in-vcan-vm): the real can-utils candump records
# vcan0 while ds402-drive-emulator serves the five drives on it and
# ds402-master home-all homes them; then the positions are read back and a
# summary of the recorded session is printed (frames per CANopen service).
#
# Usage: .ci/vcan-home-all.sh [BUILD_DIR]   (default build/default)
# Exit status: 0 when home-all and positions succeed and candump saw the
# session; 1 otherwise; 124/125 when the VM itself fails.
set -euo pipefail

. "$(dirname "$0")/lib.sh"
vcan_init vcan-home-all "$@"
emulator="$build/drive_emulator/ds402-drive-emulator"
master="$build/master/ds402-master"
config="$root/examples/robot.toml"
vcan_require "$emulator" "$master" /usr/bin/candump

# Runs under busybox sh in the guest. Waits are bounded polls, not fixed sleeps.
guest_script='
emulator=$1 master=$2 config=$3
candump -L vcan0 > /tmp/session.log &
dump=$!
"$emulator" --bus vcan0 --config "$config" --nodes 1-5 --log-level warn > /tmp/emulator.log 2>&1 &
drives=$!
i=0
until grep -q " vcan0 705#00" /tmp/session.log 2>/dev/null; do
  i=$((i + 1)); [ $i -gt 500 ] && { echo "@@home-all no boot-up of node 5 within 10 s"; cat /tmp/emulator.log; exit 1; }
  sleep 0.02
done
"$master" --bus vcan0 --config "$config" --log-level warn home-all
echo "@@home-all exit=$?"
"$master" --bus vcan0 --config "$config" --log-level warn positions
echo "@@positions exit=$?"
kill $drives; wait $drives
kill $dump; wait $dump 2>/dev/null
echo "@@frames $(wc -l < /tmp/session.log)"
sed "s/^/@@log /" /tmp/session.log
sed "s/^/@@emulator /" /tmp/emulator.log
'

log=$(mktemp)
trap 'rm -f "$log"' EXIT
set +e
"$vm" --timeout 300 --copy "$emulator" --copy "$master" --copy "$config" --copy /usr/bin/candump \
  -- sh -c "$guest_script" "vcan-home-all" "$emulator" "$master" "$config" > "$log" 2>&1
vm_status=$?
grep -v '^@@log ' "$log"
set -e
if vm_failed "$vm_status"; then
  echo "vcan-home-all: the VM failed (exit $vm_status)"
  exit "$vm_status"
fi

echo
echo "== vcan-home-all summary: ds402-master home-all over SocketCAN vcan0, recorded by candump =="
home=$(sed -n 's/^@@home-all exit=//p' "$log")
positions=$(sed -n 's/^@@positions exit=//p' "$log")
frames=$(sed -n 's/^@@frames //p' "$log")
echo "  home-all exit ${home:-none}, positions exit ${positions:-none}, candump recorded ${frames:-0} frames"
# Frames per CANopen service (function code, CiA 301 table 73), from the candump -L lines.
sed -n 's/^@@log ([0-9.]*) vcan0 \([0-9A-F]*\)#.*/\1/p' "$log" | while read -r id; do
  id=$((16#$id)); fc=$((id & 0x780))
  case $fc in
    0) echo NMT ;; 128) if ((id == 128)); then echo SYNC; else echo EMCY; fi ;;
    1408) echo "SDO server->client" ;; 1536) echo "SDO client->server" ;; 1792) echo "heartbeat/boot-up" ;;
    384|640|896|1152) echo TPDO ;; *) echo RPDO ;;
  esac
done | sort | uniq -c | sed 's/^/  /'
echo "  first frames:"
# grep -m stops reading by itself: a `| head` would SIGPIPE the writer and fail under pipefail.
grep -m 12 '^@@log ' "$log" | sed 's/^@@log /  | /'
if [[ $home == 0 && $positions == 0 && ${frames:-0} -gt 0 ]]; then
  echo "  result: PASS"
  exit 0
fi
echo "  result: FAIL"
exit 1
