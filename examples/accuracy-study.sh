#!/bin/sh
# The accuracy study (issue 7): every switch type x homing strategy, 1000
# home-all cycles each, through the master and the emulated drives on virtual
# time, plus the switch-to-index hazard sweep, on every core of this machine.
# Writes accuracy-study/ (or $1): summary.txt, summary.json, hazard.csv, the
# figures (gnuplot), the rows (cycles.csv, hazard_homings.csv), manifest.json,
# robot.toml and timing.json. Across several machines: study-parallel.sh (GNU
# parallel), study-slurm.sh (Slurm), study-k8s.yaml (Kubernetes).
#
#   examples/accuracy-study.sh [OUT_DIR] [ds402-study options, e.g. --cycles 100]
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
build=${DS402_BUILD:-$here/build/default}
out=${1:-accuracy-study}
[ $# -gt 0 ] && shift
study="$build/study/ds402-study"
if [ ! -x "$study" ]; then
  echo "accuracy-study: $study is not built; run: cmake --preset default && cmake --build --preset default --target ds402-study" >&2
  exit 2
fi
exec "$study" --config "$here/examples/robot.toml" --out "$out" "$@"
