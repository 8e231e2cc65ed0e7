#!/bin/bash
# The command-line conventions every program follows (cli/conventions.hpp,
# README "The programs"), checked on the real programs without drives:
# --version, global options after the subcommand, exit code 2 for every usage
# error, JSON failure documents with schema and exit code, --log-level, the
# generated bash completion and man page, and messages that name options that
# exist. A bus that is not there (an ipc: name without a hub) stands in for
# "the command ran": it fails with 3, not with a usage error.
#
# Usage: cli_conventions.sh VERSION ROBOT_TOML DS402_MASTER DS402_DRIVE_EMULATOR DS402_CAN
#                           DS402_KINEMATICS DS402_STUDY

set -u

version=${1:?usage: cli_conventions.sh VERSION robot.toml master emulator can kinematics study}
config=${2:?missing robot.toml}
master=${3:?missing ds402-master}
emulator=${4:?missing ds402-drive-emulator}
can=${5:?missing ds402-can}
kinematics=${6:?missing ds402-kinematics}
study=${7:?missing ds402-study}
fail_files="*.out *.err *.json"
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

# expect CODE NAME COMMAND...: runs COMMAND (stdout NAME.out, stderr NAME.err), checks its exit code.
expect() {
  local code=$1 name=$2
  shift 2
  timeout 60 "$@" > "$work/$name.out" 2> "$work/$name.err"
  local got=$?
  [ "$got" -eq "$code" ] || fail "$name: $* exited $got, expected $code"
}
json_true() { jq -e "$1" "$work/$2.out" > /dev/null || fail "$2.out: expected $1"; }

# ---- --version: "<program> <version>", exit 0 --------------------------------------------
for program in "$master" "$emulator" "$can" "$kinematics" "$study"; do
  name=$(basename "$program")
  expect 0 "version-$name" "$program" --version
  [ "$(cat "$work/version-$name.out")" = "$name $version" ] ||
    fail "$name --version printed '$(cat "$work/version-$name.out")', not '$name $version'"
done

# ---- usage errors exit 2 in every program (CLI11's own codes are 100-115) ------------------
for program in "$master" "$emulator" "$can" "$kinematics" "$study"; do
  expect 2 "bogus-$(basename "$program")" "$program" --bogus
done
expect 2 study-cycles "$study" --cycles -5
expect 2 study-switch "$study" --switch micro_switch,sideways
expect 2 emulator-seed "$emulator" --seed -1
grep -q -- '--seed' "$work/emulator-seed.err" || fail "--seed -1 is not refused naming --seed"
expect 2 emulator-seed-eq "$emulator" --seed=-1
grep -q '"-1" is not a whole number' "$work/emulator-seed-eq.err" ||
  fail "--seed=-1 is not refused as a whole number"
expect 2 emulator-seed-24 "$emulator" --seed 123456789012345678901234
grep -q '"123456789012345678901234" is not a whole number from 0 to 18446744073709551615' \
  "$work/emulator-seed-24.err" || fail "a 24-digit --seed is not refused with the range"
expect 2 study-seed "$study" --seed=-1
# home-all and trajectory --home plan the homing before the bus is opened (one check for both):
# --touch-probe needs every axis's method to have a touch-probe form (35 has none).
sed '0,/^method = 3 /s//method = 35 /' "$config" > "$work/method35.toml"
grep -q '^method = 35 ' "$work/method35.toml" || fail "could not make a configuration with method 35"
for command in "home-all --touch-probe" "trajectory --home --touch-probe"; do
  # shellcheck disable=SC2086
  expect 2 "touch-probe-35" "$master" --config "$work/method35.toml" --bus ipc:no-hub $command
  grep -q 'axis x is configured with method 35, which has no touch-probe form' "$work/touch-probe-35.err" ||
    fail "$command with method 35 is not refused naming the axis: $(cat "$work/touch-probe-35.err")"
done

# ---- global options before or after the subcommand ------------------------------------------
m=("$master" --config "$config")
expect 3 after-log-level "${m[@]}" sdo read 1 1A00:0 --log-level warn --bus ipc:no-hub
expect 3 after-json "${m[@]}" home-all --json --bus ipc:no-hub
json_true '.schema == "ds402-master/error/1" and .ok == false and .exit_code == 3' after-json
json_true '.version == "'"$version"'" and (.error | test("ds402-can hub ipc:no-hub"))' after-json
expect 3 before-json "${m[@]}" --json --bus ipc:no-hub positions
json_true '.ok == false and .exit_code == 3' before-json

# ---- with --json a failure is a document on stdout, never nothing -----------------------------
expect 2 json-bad-axis "${m[@]}" --json --bus ipc:no-hub home q
json_true '.ok == false and .exit_code == 2 and (.error | test("\"q\" is not an axis"))' json-bad-axis
expect 2 json-parse "${m[@]}" --json --no-such-option
json_true '.schema == "ds402-master/error/1" and .exit_code == 2' json-parse
expect 2 json-kinematics "$kinematics" --config "$config" --json fk 1 2
json_true '.schema == "ds402-kinematics/error/1" and .exit_code == 2' json-kinematics
expect 0 kinematics-doc "$kinematics" --config "$config" trajectory --json
json_true '.schema == "ds402-kinematics/trajectory/1" and .version == "'"$version"'" and .ok' kinematics-doc

# ---- --log-level and SPDLOG_LEVEL reach the log -------------------------------------------------
expect 0 eds-info "$emulator" --config "$config" --write-eds "$work/a.eds"
grep -q "EDS of node 1 written" "$work/eds-info.err" || fail "the info line of --write-eds is missing"
expect 0 eds-warn "$emulator" --config "$config" --write-eds "$work/b.eds" --log-level warn
grep -q "written" "$work/eds-warn.err" && fail "--log-level warn still logs info lines"
SPDLOG_LEVEL=warn expect 0 eds-env "$emulator" --config "$config" --write-eds "$work/c.eds"
grep -q "written" "$work/eds-env.err" && fail "SPDLOG_LEVEL=warn still logs info lines"
SPDLOG_LEVEL=warn expect 0 eds-option "$emulator" --config "$config" --write-eds "$work/d.eds" \
  --log-level info
grep -q "written" "$work/eds-option.err" || fail "--log-level does not win over SPDLOG_LEVEL"

# ---- file paths the user gives are bad arguments (2) ----------------------------------------
expect 2 write-eds-path "$emulator" --config "$config" --write-eds /nonexistent-dir/x.eds
touch "$work/a-file"
expect 2 store-dir "$emulator" --config "$config" --bus ipc:store --store-dir "$work/a-file/sub"
grep -q -- "--store-dir" "$work/store-dir.err" || fail "a bad --store-dir is not named"
"$can" hub ipc:pcap > "$work/hub.out" 2> "$work/hub.err" &
pids+=("$!")
wait_for 20 "the hub socket" test -S "$work/pcap.sock"
expect 2 pcap-path "$can" dump ipc:pcap --pcap /nonexistent-dir/x.pcap -n 1
grep -q -- "--pcap" "$work/pcap-path.err" || fail "a bad --pcap path is not named"

# ---- messages name options that exist -------------------------------------------------------------
timeout 10 "$can" dump vcan0 -n 1 --timeout 0.1 > "$work/dump-vcan.out" 2> "$work/dump-vcan.err"
grep -q -- "--bus" "$work/dump-vcan.err" && fail "ds402-can dump suggests --bus, which it does not take"

# ---- the generated bash completion and man page ------------------------------------------------------
expect 0 completion "$master" --generate-completion
bash -n "$work/completion.out" || fail "the bash completion of ds402-master is not valid bash"
# shellcheck disable=SC1091
. "$work/completion.out"
complete_words() {
  COMP_WORDS=("$@")
  COMP_CWORD=$((${#COMP_WORDS[@]} - 1))
  COMPREPLY=()
  _ds402_master
  echo "${COMPREPLY[*]}"
}
[[ " $(complete_words ds402-master sd) " == *" sdo "* ]] || fail "completion of 'sd' lacks sdo"
[[ " $(complete_words ds402-master sdo "") " == *" read "* ]] || fail "completion after sdo lacks read"
[[ " $(complete_words ds402-master home-all --) " == *" --order "* ]] ||
  fail "completion after home-all lacks --order"
[[ " $(complete_words ds402-master home-all --) " == *" --json "* ]] ||
  fail "completion after home-all lacks the global --json"
# Options whose values are a fixed set complete those values, and only them.
[[ "$(complete_words ds402-master trajectory --mode "")" == "pp csp" ]] ||
  fail "completion after trajectory --mode is not 'pp csp': $(complete_words ds402-master trajectory --mode "")"
[[ "$(complete_words ds402-master sdo read 1 6064 --type i)" == "i8 i16 i32 i64" ]] ||
  fail "completion of sdo read --type i is not the signed types"
[[ "$(complete_words ds402-master home-all --log-level w)" == "warn" ]] ||
  fail "completion of the global --log-level w (after a subcommand) is not warn"
expect 0 man "$master" --generate-man
grep -q '^\.TH DS402-MASTER 1' "$work/man.out" || fail "the man page has no .TH line"
grep -q '^\.SS "ds402\\-master sdo read"' "$work/man.out" || fail "the man page lacks sdo read"
grep -q 'home\\-all' "$work/man.out" || fail "the man page lacks home-all"
for program in "$emulator" "$can" "$kinematics" "$study"; do
  expect 0 "completion-$(basename "$program")" "$program" --generate-completion
  bash -n "$work/completion-$(basename "$program").out" ||
    fail "the bash completion of $(basename "$program") is not valid bash"
done
# shellcheck disable=SC1091
. "$work/completion-$(basename "$study").out"
COMP_WORDS=(ds402-study --switch o)
COMP_CWORD=2
COMPREPLY=()
_ds402_study
[[ "${COMPREPLY[*]}" == "optical" ]] || fail "completion of ds402-study --switch o is not optical: ${COMPREPLY[*]}"

echo "ok: --version, usage exit 2, options after the subcommand, JSON failures, log level, completion (values too), man"
