#!/bin/sh
# The accuracy study (issue 7): every switch type x homing strategy, 1000
# home-all cycles each, through the master and the emulated drives on virtual
# time, plus the switch-to-index hazard sweep. Writes accuracy-study/ (or $1):
# summary.txt, cycles.csv, summary.json, hazard.csv, plots (gnuplot).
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
