#!/bin/bash
# ds402-study --shard and merge (issue 18, point 4): three shards of a small
# study, merged, are byte for byte one run of the same study: every file of
# the folder (rows, manifest, robot.toml, summary.txt/json, hazard table, plot
# data, plots.gp and, with gnuplot, the PNGs) but timing.json, which records
# how long each run took. Then the merge's refusals: a missing shard, a shard
# twice, another seed, another configuration, an edited folder (exit 2, the
# shard named).
#
#   shard_merge.sh DS402_STUDY ROBOT_TOML
set -u
. "$(dirname "${BASH_SOURCE[0]}")/../e2e/lib.sh"
study=$1 config=$2
fail_files="*.err"
# Small but real: 4 cycles x 2 switch types x 2 strategies (shards of 1, 1 and
# 2 cycles), 3 x 2 hazard homings (2 per shard).
base=(--config "$config" --cycles 4 --switch micro_switch,optical --strategy switch_only,switch_index
      --hazard-steps 3)
opts=("${base[@]}" --seed 5 --hazard-homings 2)

"$study" "${opts[@]}" --out "$work/one" > "$work/one.out" 2> "$work/one.err" || fail "one run exited $?"
# --threads above the old cap of 64 (and above the shard's 4 cycles: no idle threads are started).
"$study" "${opts[@]}" --threads 65 --out "$work/s0" --shard 0/3 > "$work/s0.out" 2> "$work/s0.err" || fail "shard 0/3 exited $?"
# The index from the environment, as a Kubernetes Indexed Job and a Slurm array give it.
JOB_COMPLETION_INDEX=1 "$study" "${opts[@]}" --out "$work/s1" --shard env/3 > "$work/s1.out" 2> "$work/s1.err" \
  || fail "shard env/3 (JOB_COMPLETION_INDEX=1) exited $?"
SLURM_ARRAY_TASK_ID=3 SLURM_ARRAY_TASK_MIN=1 "$study" "${opts[@]}" --out "$work/s2" --shard env/3 \
  > "$work/s2.out" 2> "$work/s2.err" || fail "shard env/3 (SLURM_ARRAY_TASK_ID=3, MIN=1) exited $?"
grep -q '"cycle_range": \[\s*2,\s*4\s*\]' <(tr -d '\n' < "$work/s2/manifest.json") \
  || fail "shard 2/3 of 4 cycles should hold cycles 2..4: $(cat "$work/s2/manifest.json")"
grep -q '"threads": 4' "$work/s0/timing.json" || fail "--threads 65 on 4 cycles: $(cat "$work/s0/timing.json")"
[ ! -e "$work/s1/summary.txt" ] || fail "a shard wrote a report of its part alone"

# Given in any order: the merge sorts them by their ranges.
"$study" merge "$work/s2" "$work/s0" "$work/s1" --out "$work/merged" > "$work/merge.out" 2> "$work/merge.err" \
  || fail "merge exited $?"

files=$(cd "$work/one" && find . -type f ! -name timing.json | sort)
[ "$(cd "$work/merged" && find . -type f ! -name timing.json | sort)" = "$files" ] \
  || fail "the merged folder has other files than one run: $(diff <(echo "$files") <(cd "$work/merged" && find . -type f ! -name timing.json | sort))"
for f in summary.txt summary.json cycles.csv hazard_homings.csv hazard.csv manifest.json robot.toml plots.gp; do
  echo "$files" | grep -qx "./$f" || fail "one run wrote no $f"
done
compared=0
for f in $files; do
  cmp "$work/one/$f" "$work/merged/$f" || fail "merged $f differs from one run's: $(diff "$work/one/$f" "$work/merged/$f" | head -20)"
  compared=$((compared + 1))
done
echo "$compared files byte-identical: $(echo $files)"
if command -v gnuplot > /dev/null; then
  for png in tool_error.png spread.png hazard.png error_switch_only.png; do
    echo "$files" | grep -qx "./$png" || fail "gnuplot is installed but no $png was written"
  done
fi
[ -s "$work/one/timing.json" ] && [ -s "$work/merged/timing.json" ] || fail "no timing.json"
grep -q '"wall_s"' "$work/one/summary.json" && fail "summary.json carries a wall time: it would differ from run to run"
grep -q '"schema": *"ds402-study/summary/1"' "$work/one/summary.json" || fail "summary.json has no schema key (docs/JSON.md)"

# Refusals: exit 2, the shard and what differs named, nothing written.
refuse() {
  local what=$1 pattern=$2
  shift 2
  "$study" merge "$@" --out "$work/refused" > "$work/refuse.out" 2> "$work/refuse.err"
  local rc=$?
  [ "$rc" -eq 2 ] || fail "$what: merge exited $rc, not 2: $(cat "$work/refuse.err")"
  grep -q -- "$pattern" "$work/refuse.err" || fail "$what: the message does not say '$pattern': $(cat "$work/refuse.err")"
  [ ! -e "$work/refused/summary.txt" ] || fail "$what: a refused merge wrote a report"
  echo "refused, $what: $(cat "$work/refuse.err")"
}
refuse "a missing shard" "cycles 1..2 are in no shard" "$work/s0" "$work/s2"
cp -r "$work/s2" "$work/s2again"
refuse "a shard twice" "both hold cycles 2..4" "$work/s0" "$work/s1" "$work/s2" "$work/s2again"
"$study" "${base[@]}" --seed 6 --hazard-homings 2 --out "$work/seed6" --shard 1/3 > /dev/null 2> "$work/seed6.err" || fail "seed 6 shard exited $?"
refuse "another seed" "shard $work/seed6 has seed 6" "$work/s0" "$work/seed6" "$work/s2"
"$study" "${base[@]}" --seed 5 --hazard-homings 3 --out "$work/other" --shard 1/3 > /dev/null 2> "$work/other.err" \
  || fail "other-options shard exited $?"
refuse "other options" "shard $work/other has configuration hash" "$work/s0" "$work/other" "$work/s2"
cp -r "$work/s1" "$work/edited"
echo "# edited" >> "$work/edited/robot.toml"
refuse "an edited robot.toml" "was edited after the run" "$work/s0" "$work/edited" "$work/s2"
mkdir "$work/empty"
refuse "a folder that is not a study" "empty/manifest.json" "$work/s0" "$work/empty"
# A folder that is not ours may hold anything: a FIFO is refused by its type, never waited on.
mkdir "$work/fifo" && mkfifo "$work/fifo/manifest.json"
refuse "a manifest that is a FIFO" "fifo/manifest.json is a FIFO, not a regular file" "$work/s0" "$work/fifo"
head -n 3 "$work/s1/cycles.csv" > "$work/cut.csv" && cp -r "$work/s1" "$work/cut" && mv "$work/cut.csv" "$work/cut/cycles.csv"
refuse "cut-off rows" "run the shard again" "$work/s0" "$work/cut" "$work/s2"
"$study" "${opts[@]}" --shard 3/3 --out "$work/bad" > /dev/null 2> "$work/bad.err"
[ $? -eq 2 ] && grep -q 'I = 3 is not in 0..2' "$work/bad.err" || fail "--shard 3/3 was not refused: $(cat "$work/bad.err")"
env -u JOB_COMPLETION_INDEX -u SLURM_ARRAY_TASK_ID "$study" "${opts[@]}" --shard env/3 --out "$work/bad" > /dev/null 2> "$work/bad.err"
[ $? -eq 2 ] && grep -q 'neither JOB_COMPLETION_INDEX' "$work/bad.err" || fail "--shard env/3 without an index was not refused: $(cat "$work/bad.err")"
# A configuration that is a device is refused before it is read (/dev/zero never ends).
timeout 60 "$study" --config /dev/zero --cycles 1 --out "$work/zero" > /dev/null 2> "$work/zero.err"
rc=$?
[ $rc -eq 2 ] && grep -q '/dev/zero is a character device, not a regular file' "$work/zero.err" ||
  fail "--config /dev/zero exited $rc: $(cat "$work/zero.err")"
echo "PASS"
