#!/usr/bin/env bash
# Fly a `safeland eval-mission` study on a Slurm cluster as a job array, then merge it.
#
#   scripts/study-slurm.sh --out study/ --shards 40 [--safeland PATH] [--wait] [--sbatch-args "-p batch"] \
#       -- configs/paper.yaml configs/occupancy_interval.yaml -n 200 --render-scale 0.5 --fps 10
#
# Everything after `--` is the study's eval-mission command line. Array task K of N flies
# `eval-mission ... --shard K/N -j 1` on one CPU and writes study/shard-K-of-N.csv (and its settings)
# only when it is whole; a job that depends on the whole array (afterok) runs `safeland eval merge`
# into study/study.csv and study/study.md, the same rows and table as one run of the whole study
# (docs/mission-evaluation.md). Submitting again with the same arguments re-flies only the shards
# that are missing. --wait blocks until the merge has run (sbatch --wait).
# The nodes need the same safeland build and pipeline files at the same paths (a shared file system).
set -euo pipefail

if [ "${1:-}" = "--array-task" ]; then  # inside the job array: $2 = the study folder
  out=$2
  shards=$(cat "$out/study.shards")
  k=${SLURM_ARRAY_TASK_ID:?not inside a Slurm job array}
  final="$out/shard-$k-of-$shards.csv"
  [ -f "$final" ] && { echo "shard $k/$shards already written"; exit 0; }
  mapfile -d '' study < "$out/study.args"
  tmp="$out/.shard-$k-of-$shards.$SLURM_JOB_ID.csv"
  rm -f "$tmp" "$tmp.settings.json"
  status=0
  "$(cat "$out/study.safeland")" eval-mission "${study[@]}" --shard "$k/$shards" -j 1 -q --csv "$tmp" || status=$?
  [ "$status" -le 1 ] || exit "$status"  # 1: some mission ended in "error", still a row of the study
  mv "$tmp.settings.json" "$final.settings.json"
  mv "$tmp" "$final"  # last: a shard file exists only when it is whole
  exit 0
fi

out="" shards="" safeland="$(cd "$(dirname "$0")/.." && pwd)/build/bin/safeland" wait_flag="" sbatch_args=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --shards) shards=$2; shift 2 ;;
    --safeland) safeland=$2; shift 2 ;;
    --wait) wait_flag=--wait; shift ;;
    --sbatch-args) sbatch_args=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "study-slurm: unknown option '$1' (the study's arguments go after --)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] && [ -n "$shards" ] && [ $# -gt 0 ] || { sed -n '2,14p' "$0" >&2; exit 2; }
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "study-slurm: --shards must be a positive number, got '$shards'" >&2; exit 2; }
for a in "$@"; do
  case "$a" in --shard|--csv|--resume|-j|--jobs|--markdown)
    echo "study-slurm: $a is set by this script; leave it out of the study's arguments" >&2; exit 2 ;;
  esac
done
[ -x "$safeland" ] || { echo "study-slurm: $safeland is not an executable (give --safeland)" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
printf '%s\0' "$@" > "$out/study.args"
echo "$shards" > "$out/study.shards"
readlink -f "$safeland" > "$out/study.safeland"

# shellcheck disable=SC2086  # sbatch_args are words on purpose
array=$(sbatch --parsable $sbatch_args --array="1-$shards" --cpus-per-task=1 --job-name=safeland-study \
          --chdir="$PWD" --output="$out/slurm-%A_%a.log" "$0" --array-task "$out")
files=()
for k in $(seq 1 "$shards"); do files+=("$out/shard-$k-of-$shards.csv"); done
merge_cmd=$(printf '%q ' "$(cat "$out/study.safeland")" eval merge "${files[@]}" --csv "$out/study.csv" --markdown "$out/study.md")
# shellcheck disable=SC2086
merge=$(sbatch --parsable $sbatch_args $wait_flag --dependency="afterok:${array%%;*}" --job-name=safeland-merge \
          --output="$out/slurm-merge-%j.log" --wrap "$merge_cmd")
echo "study-slurm: array job ${array%%;*} ($shards shards), merge job ${merge%%;*} -> $out/study.csv"
