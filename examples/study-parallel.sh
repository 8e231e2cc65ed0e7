#!/bin/sh
# The accuracy study split into shards run by GNU parallel (Debian package
# `parallel`), on this machine or on several hosts over ssh, then merged:
#
#   examples/study-parallel.sh OUT_DIR [ds402-study options, e.g. --cycles 100]
#
# Environment:
#   SHARDS       how many shards (default 2 per host, so a fast host takes more of
#                them); the results do not depend on it. Each host runs one shard at
#                a time on all its cores (ds402-study's --threads default).
#   HOSTS        GNU parallel's --sshlogin list, comma-separated (default ':', this
#                machine). Each host needs ds402-study at DS402_STUDY (or on PATH)
#                and ssh + rsync; GNU parallel copies robot.toml there and brings
#                each shard's folder back (--transferfile, --return, --cleanup).
#   DS402_STUDY  the program (default: build/default/study/ds402-study beside this
#                checkout, else ds402-study on PATH)
#   DS402_CONFIG the robot configuration (default: examples/robot.toml)
#
# Writes OUT_DIR/shard-I/ (each shard's rows and manifest) and OUT_DIR/merged/,
# the whole study's report: byte for byte what one ds402-study run writes.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 1 ] || { echo "usage: $0 OUT_DIR [ds402-study options]" >&2; exit 2; }
out=$1
shift
command -v parallel >/dev/null 2>&1 || {
  echo "study-parallel: GNU parallel is not installed: apt-get install parallel (cmake/install-deps.sh)" >&2
  exit 2
}
study=${DS402_STUDY:-$here/build/default/study/ds402-study}
[ -x "$study" ] || study=$(command -v ds402-study) || {
  echo "study-parallel: no ds402-study: build it (cmake --build --preset default --target ds402-study) or set DS402_STUDY" >&2
  exit 2
}
config=${DS402_CONFIG:-$here/examples/robot.toml}
hosts=${HOSTS:-:}
host_count=$(echo "$hosts" | tr ',' '\n' | grep -c .)
shards=${SHARDS:-$((2 * host_count))}

mkdir -p "$out"
cp "$config" "$out/robot.toml"
cd "$out"
rm -rf shard-* merged
# Remote hosts get robot.toml and give back their shard's folder; on ':' alone
# there is nothing to copy.
remote=""
[ "$hosts" = ":" ] || remote="--transferfile robot.toml --return shard-{} --cleanup"
# Every shard runs the same command but for --shard I/N and writes shard-I/.
# --halt now,fail=1: one failed shard stops the rest (merge would refuse a gap anyway).
# shellcheck disable=SC2086
parallel --sshlogin "$hosts" --jobs 1 --halt now,fail=1 $remote \
  "$study" --config robot.toml --out 'shard-{}' --shard '{}'/"$shards" "$@" \
  ::: $(seq 0 $((shards - 1)))
"$study" merge shard-*/ --out merged
