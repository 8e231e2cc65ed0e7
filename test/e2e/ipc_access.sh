#!/bin/bash
# Who may use an ipc: bus, with the real programs: a socket folder others may
# write to (mode 0777) and, as root, one owned by another user (uid 65534) make
# the hub, the emulator and the master exit 3 with a message that names the
# folder and what to do; as root, a hub run by another user (an impostor that
# binds the socket, then listens as uid 65534) is refused by the master (exit 3).
#
# Usage: ipc_access.sh DS402_CAN DS402_DRIVE_EMULATOR DS402_MASTER ROBOT_TOML PYTHON3
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

set -u

can=${1:?usage: ipc_access.sh ds402-can ds402-drive-emulator ds402-master robot.toml python3}
emulator=${2:?missing ds402-drive-emulator}
master=${3:?missing ds402-master}
config=${4:?missing robot.toml}
python=${5:?missing python3}
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

# expect_refusal NAME TEXT: each program on DS402_IPC_DIR=$work/NAME exits 3 saying TEXT.
expect_refusal() {
  local name=$1 text=$2 status
  DS402_IPC_DIR=$work/$name timeout 20 "$can" hub ipc:bus > /dev/null 2> "$work/$name-hub.err"
  status=$?
  [ $status -eq 3 ] || fail "ds402-can hub in $name exited $status, not 3"
  DS402_IPC_DIR=$work/$name timeout 20 "$emulator" --bus ipc:bus --config "$config" \
    > /dev/null 2> "$work/$name-emulator.err"
  status=$?
  [ $status -eq 3 ] || fail "the emulator in $name exited $status, not 3"
  DS402_IPC_DIR=$work/$name timeout 20 "$master" --bus ipc:bus --config "$config" scan \
    > /dev/null 2> "$work/$name-master.err"
  status=$?
  [ $status -eq 3 ] || fail "the master in $name exited $status, not 3"
  for program in hub emulator master; do
    grep -q "refusing the socket folder $work/$name" "$work/$name-$program.err" ||
      fail "$program does not name the folder $work/$name"
    grep -qF "$text" "$work/$name-$program.err" || fail "$program does not say '$text'"
  done
  [ -e "$work/$name/bus.sock" ] && fail "a socket was made in the refused folder $name"
  return 0
}

mkdir -m 0700 "$work/open" && chmod 0777 "$work/open"
# A socket file the master would connect to, were the folder not refused first.
expect_refusal open "its mode is 0777, writable by its group and others"

if [ "$(id -u)" -ne 0 ]; then
  echo "skipped the foreign-owner and impostor checks: they need root (chown, setuid)"
  echo "ok: a folder others may write to is refused"
  exit 0
fi

mkdir -m 0700 "$work/theirs" && chown 65534:65534 "$work/theirs"
expect_refusal theirs "belongs to uid 65534"

# The impostor: binds ipc:imp as root, listens as uid 65534 (SO_PEERCRED shows
# who listened), holds on until stdin closes.
mkdir -m 0700 "$work/imp"
exec 3> >(exec "$python" -c '
import os, socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
s.bind(sys.argv[1])
os.setgid(65534)
os.setuid(65534)
s.listen(4)
print("listening", flush=True)
sys.stdin.read()
' "$work/imp/bus.sock" > "$work/impostor.out" 2>&1)
wait_for 20 "the impostor" grep -q listening "$work/impostor.out"
DS402_IPC_DIR=$work/imp timeout 20 "$master" --bus ipc:bus --config "$config" scan > /dev/null 2> "$work/imp-master.err"
status=$?
exec 3>&-
[ $status -eq 3 ] || fail "the master talking to an impostor hub exited $status, not 3"
grep -q "refusing the hub at $work/imp/bus.sock: it runs as uid 65534" "$work/imp-master.err" ||
  fail "the master does not name the impostor's user"
grep -q "impersonating" "$work/imp-master.err" || fail "the master does not say what it may be"
echo "ok: unsafe folders and an impostor hub are refused, exit 3"
