#!/bin/bash
# examples/study-parallel.sh (issue 18, point 5) on this machine: GNU parallel
# runs two shards of a small study, ds402-study merge puts them together.
# Skipped (77) without GNU parallel (apt-get install parallel).
#
#   study_parallel.sh EXAMPLE DS402_STUDY ROBOT_TOML
set -u
. "$(dirname "${BASH_SOURCE[0]}")/../e2e/lib.sh"
example=$1 study=$2 config=$3
command -v parallel > /dev/null || { echo "SKIP: GNU parallel is not installed (apt-get install parallel)"; exit 77; }
fail_files="*.out *.err"
SHARDS=2 DS402_STUDY=$study DS402_CONFIG=$config sh "$example" "$work/study" \
  --cycles 2 --switch optical --strategy switch_only,switch_index --hazard-steps 2 --hazard-homings 1 --no-plots \
  > "$work/example.out" 2> "$work/example.err" || fail "the example exited $?"
for s in 0 1; do
  [ -s "$work/study/shard-$s/manifest.json" ] || fail "shard $s wrote no manifest"
done
[ -s "$work/study/merged/summary.txt" ] || fail "the merge wrote no summary.txt"
# Both cycles of each block and both hazard homings are in the merged rows.
rows=$(($(wc -l < "$work/study/merged/cycles.csv") - 1))
[ "$rows" -eq 4 ] || fail "merged cycles.csv has $rows rows, not 2 cycles x 2 strategies"
grep -q 'optical              switch_index' "$work/study/merged/summary.txt" || fail "the summary has no optical / switch_index row"
echo "PASS: $(grep -c . "$work/study/merged/cycles.csv") lines of rows merged from 2 shards"
