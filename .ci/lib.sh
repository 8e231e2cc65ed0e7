# Shared set-up of the .ci/vcan-*.sh scripts, which run their command inside
# the throw-away vcan VM (run-in-vcan-vm, beside the clone in
# ../shared/tools/vcan-vm/). Sourced, not run:
#
#   . "$(dirname "$0")/lib.sh"
#   vcan_init vcan-tests "$@"      # sets root, build, vm; cd's to the repository
#   vcan_require "$build/test/canopen/test_socketcan" /usr/bin/candump
#   "$vm" --timeout 300 ... ; vm_failed $? && exit $?
#
# The VM tool's path defaults to ../shared/tools/vcan-vm/run-in-vcan-vm beside
# the clone, where CI puts it; VCAN_VM_TOOL overrides it (a git worktree has no
# ../shared beside it).

# fail MESSAGE...: the script's name, the message, exit 1.
fail() {
  printf '%s: %s\n' "${vcan_script:-ci}" "$*" >&2
  exit 1
}

# vcan_init NAME [BUILD_DIR]: BUILD_DIR (default build/default) is taken from
# the caller's current directory when relative; then cd to the repository.
vcan_init() {
  vcan_script=$1
  shift
  root=$(git -C "$(dirname "${BASH_SOURCE[0]}")" rev-parse --show-toplevel)
  if [[ $# -gt 0 && -n $1 ]]; then
    build=$(realpath -m -- "$1")
  else
    build="$root/build/default"
  fi
  vm=${VCAN_VM_TOOL:-"$root/../shared/tools/vcan-vm/run-in-vcan-vm"}
  cd "$root"
  [[ -x $vm ]] || fail "the vcan VM tool is missing: $vm (CI puts ../shared beside the clone; or set VCAN_VM_TOOL)"
  # Software emulation unless told otherwise: on nested-virtualisation hosts
  # that expose /dev/kvm, qemu's KVM path was seen to die at boot ("KVM
  # internal error ... emulation failure") and hang until the timeout; TCG is
  # the measured, reliable path (~4 s of boot).
  export VCAN_VM_ACCEL=${VCAN_VM_ACCEL:-tcg}
}

# vcan_require FILE...: each must be an executable (a build product or can-utils).
vcan_require() {
  local f
  for f in "$@"; do
    case $f in
      /usr/bin/*) [[ -x $f ]] || fail "$f is missing: install can-utils (apt-get install can-utils)" ;;
      *) [[ -x $f ]] || fail "$f is missing: build first (cmake --build $build)" ;;
    esac
  done
}

# vm_failed STATUS: true for the VM tool's own failures (124 time-out, 125 VM).
vm_failed() {
  [[ $1 == 124 || $1 == 125 ]]
}
