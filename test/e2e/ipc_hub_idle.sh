#!/bin/bash
# The done-when of issue 20: the hub's memory with 1000 idle clients stays
# under 64 MB. ds402-can hub (--max-clients 1024), 1000 clients that never
# read or write, 100 frames through the hub; VmRSS from /proc, printed.
#
# Usage: ipc_hub_idle.sh DS402_CAN PYTHON3

set -u

# A sanitizer's allocator (ASan's quarantine and shadow memory) says nothing
# about the hub's own memory: the bound is checked in the plain build only.
if [ -n "${DS402_SANITIZED:-}" ]; then
  echo "skipped: a sanitizer build (${DS402_SANITIZED}); the memory bound is checked in the default build"
  exit 77
fi

can=${1:?usage: ipc_hub_idle.sh ds402-can python3}
python=${2:?missing python3}
here=$(dirname "${BASH_SOURCE[0]}")
. "$here/lib.sh"

"$can" hub ipc:idle --max-clients 1024 > "$work/hub.out" 2> "$work/hub.err" &
hub_pid=$!
pids+=("$hub_pid")
wait_for 20 "the hub's socket" test -S "$work/idle.sock"
"$python" "$here/ipc_hub_load.py" idle "$work/idle.sock" 1000 "$hub_pid" 64 || fail "the idle clients"
grep -q "refused" "$work/hub.err" && fail "the hub refused a client below its limit"
echo "ok: 1000 idle clients"
