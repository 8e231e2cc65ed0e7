#!/usr/bin/env bash
# CI: the SocketCAN tests, for real, inside a throw-away VM that has vcan0 and
# vcan1 (../shared/tools/vcan-vm/run-in-vcan-vm, set up by .ci/lib.sh; the
# host kernel may have no CAN at all). One VM boot runs, from an existing build:
#   1. test_socketcan "~[interop]"  the SocketCanBus transport tests
#   2. test_socketcan "[interop]"   the interop tests against the real can-utils
#                                   (/usr/bin/candump and /usr/bin/cansend, copied in)
# and a summary is printed at the end.
#
# Usage: .ci/vcan-tests.sh [BUILD_DIR]   (default build/default; a relative
#        path is taken from the current directory)
# Needs: the build's test/canopen/test_socketcan, can-utils on the host, and
# ../shared beside the clone. Exit status: 0 when both parts pass, else 1
# (test failures) or the VM tool's own status (124 timeout, 125 VM failure).
# VCAN_VM_ACCEL is passed to the VM tool; it defaults to tcg (.ci/lib.sh says why).
set -euo pipefail

. "$(dirname "$0")/lib.sh"
vcan_init vcan-tests "$@"
test_bin="$build/test/canopen/test_socketcan"
vcan_require "$test_bin" /usr/bin/candump /usr/bin/cansend

# The guest script: each part's Catch2 output, then a marker line with its
# exit status for the summary. Runs under busybox sh in the guest.
guest_script='
run_part() {
  name=$1; shift
  echo "== vcan-tests: $name =="
  "$@"
  echo "@@vcan-tests $name exit=$?"
}
echo "@@vcan-tests guest kernel $(uname -r)"
run_part transport "$0" --order decl --durations yes "~[interop]"
run_part interop "$0" --order decl "[interop]"
'

log=$(mktemp)
trap 'rm -f "$log"' EXIT
start=$(date +%s.%N)
set +e
"$vm" --timeout 300 \
  --copy "$test_bin" --copy /usr/bin/candump --copy /usr/bin/cansend \
  -- sh -c "$guest_script" "$test_bin" 2>&1 | tee "$log"
vm_status=${PIPESTATUS[0]}
set -e
elapsed=$(awk -v s="$start" -v e="$(date +%s.%N)" 'BEGIN { printf "%.1f", e - s }')

# One line per part: its status and Catch2's own summary line.
part_summary() {
  local name=$1 status catch_line
  status=$(sed -n "s/^@@vcan-tests $name exit=\([0-9]*\).*/\1/p" "$log" | tail -n 1)
  catch_line=$(awk -v part="== vcan-tests: $name ==" '
      $0 == part { on = 1; next }
      on && /^== vcan-tests: / { on = 0 }
      on && /^(All tests passed|test cases:)/ { line = $0 }
      END { print line }' "$log")
  if [[ -z $status ]]; then
    printf '  %-10s did not finish\n' "$name"
    return 1
  fi
  if [[ $status == 0 ]]; then
    printf '  %-10s PASS  %s\n' "$name" "$catch_line"
  else
    printf '  %-10s FAIL (exit %s)  %s\n' "$name" "$status" "$catch_line"
    return 1
  fi
}

echo
echo "== vcan-tests summary (vcan VM, $(sed -n 's/^@@vcan-tests guest kernel //p' "$log" | tail -n 1), accel $VCAN_VM_ACCEL, ${elapsed} s wall) =="
ok=1
part_summary transport || ok=0
part_summary interop || ok=0
if vm_failed "$vm_status"; then
  echo "  the VM itself failed (run-in-vcan-vm exit $vm_status; its messages are above)"
  exit "$vm_status"
fi
if [[ $ok == 1 ]]; then
  echo "  result: PASS"
  exit 0
fi
echo "  result: FAIL"
exit 1
