# What the bash end-to-end scripts share; source it right after `set -u`:
#
#   . "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
#
# It gives the script
#   $work          a scratch folder, removed at exit; also DS402_IPC_DIR, so
#                  every ipc:NAME the script uses is a hub of its own
#   pids           an array: append the background processes the script starts;
#                  at exit each gets SIGTERM and is waited for
#   fail MESSAGE   prints "FAIL: MESSAGE" and the tail of the files in $work
#                  matching $fail_files (default "*.out *.err *.log"), exits 1
#   wait_for SECONDS DESCRIPTION COMMAND...
#                  polls COMMAND until it succeeds; fails after SECONDS
# Every wait is for a condition and bounded; nothing sleeps a fixed time.

work=$(mktemp -d)
export DS402_IPC_DIR=$work
pids=()
fail_files=${fail_files:-"*.out *.err *.log"}

cleanup() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null; done
  wait 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT

fail() {
  echo "FAIL: $*" >&2
  local pattern f
  for pattern in $fail_files; do
    for f in "$work"/$pattern; do
      [ -f "$f" ] && { echo "--- $(basename "$f")" >&2; tail -n 80 "$f" >&2; }
    done
  done
  exit 1
}

wait_for() {
  local limit=$1 what=$2
  shift 2
  local deadline=$((SECONDS + limit))
  until "$@"; do
    [ "$SECONDS" -ge "$deadline" ] && fail "timed out after ${limit}s waiting for $what"
    sleep 0.02
  done
}

# use_python_can PYTHON PACKAGE_DIR: skips the test (exit 77) when PYTHON has no
# python-can; else pip-installs the ds402ipc interface from PACKAGE_DIR (a copy:
# pip builds in the tree it is given) into $work/site, offline, and puts it on
# PYTHONPATH, so the can.interface entry point is registered as for a user.
use_python_can() {
  local python=$1 package=$2
  "$python" -c 'import can' 2>/dev/null \
    || { echo "SKIP: $python has no python-can (apt-get install python3-can)"; exit 77; }
  cp -r "$package" "$work/python-src"
  "$python" -m pip install --quiet --root-user-action=ignore --no-build-isolation --no-deps --no-index \
    --target "$work/site" "$work/python-src" > "$work/pip.out" 2>&1 \
    || fail "pip could not install $package from the checkout"
  export PYTHONPATH="$work/site"
}
