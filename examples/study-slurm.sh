#!/bin/sh
# The accuracy study as a Slurm job array, one shard per array task, and a
# merge job that runs when every shard has succeeded (afterok):
#
#   examples/study-slurm.sh OUT_DIR [ds402-study options, e.g. --cycles 10000]
#
# run on a login node; OUT_DIR must be on a file system every node sees.
# Environment: SHARDS (array size, default 8), CPUS (cores per shard, default 4),
# TIME (each task's limit, default 01:00:00), DS402_STUDY (ds402-study on the
# nodes, default: on PATH), DS402_CONFIG (default: examples/robot.toml beside
# this script), SBATCH_ARGS (more sbatch options: --partition=..., --account=...).
#
# Each task runs `ds402-study --shard env/SHARDS`: the shard index is
# SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN, so the array is 0-(SHARDS-1) here.
set -eu

case "${1:-}" in
  --shard-task)
    # Inside the array task (sbatch runs this script again with --shard-task).
    shift
    out=$1 shards=$2
    shift 2
    exec "$DS402_STUDY" --config "$out/robot.toml" --out "$out/shard-$SLURM_ARRAY_TASK_ID" \
      --shard "env/$shards" --threads "${SLURM_CPUS_PER_TASK:-1}" "$@"
    ;;
  --merge-task)
    shift
    out=$1
    exec "$DS402_STUDY" merge "$out"/shard-*/ --out "$out/merged"
    ;;
esac

here=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 1 ] || { echo "usage: $0 OUT_DIR [ds402-study options]" >&2; exit 2; }
command -v sbatch >/dev/null 2>&1 || { echo "study-slurm: no sbatch here: run this on a Slurm login node" >&2; exit 2; }
out=$(mkdir -p "$1" && cd "$1" && pwd)
shift
shards=${SHARDS:-8}
export DS402_STUDY="${DS402_STUDY:-$(command -v ds402-study || echo ds402-study)}"
cp "${DS402_CONFIG:-$here/examples/robot.toml}" "$out/robot.toml"
cp "$0" "$out/study-slurm.sh"

# shellcheck disable=SC2086
array=$(sbatch --parsable --job-name=ds402-study --array="0-$((shards - 1))" --cpus-per-task="${CPUS:-4}" \
  --time="${TIME:-01:00:00}" --output="$out/slurm-shard-%a.log" --export=ALL ${SBATCH_ARGS:-} \
  "$out/study-slurm.sh" --shard-task "$out" "$shards" "$@")
# shellcheck disable=SC2086
merge=$(sbatch --parsable --job-name=ds402-study-merge --dependency="afterok:${array%%;*}" --cpus-per-task=1 \
  --time=00:30:00 --output="$out/slurm-merge.log" --export=ALL ${SBATCH_ARGS:-} \
  "$out/study-slurm.sh" --merge-task "$out")
echo "submitted: shards job $array (array 0-$((shards - 1))), merge job $merge after it; result in $out/merged"
