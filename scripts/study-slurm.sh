#!/usr/bin/env bash
# Run a `safeland eval-mission` study (or eval-zones, eval-tracker table2, compare) on a Slurm
# cluster as a job array, then merge it.
#
#   scripts/study-slurm.sh --out study/ --shards 40 [--tool TOOL] [--safeland PATH] [--wait] [--sbatch-args "-p batch"] \
#       -- configs/paper.yaml configs/occupancy_interval.yaml -n 200 --render-scale 0.5 --fps 10
#
# Everything after `--` is the study's command line for --tool: eval-mission (the default),
# eval-zones, eval-tracker (its arguments start with table2) or compare. Array task K of N runs
# `TOOL ... --shard K/N` (eval-mission with -j 1) on one CPU and writes study/shard-K-of-N.csv (and
# its .settings.json and .units.jsonl) only when it is whole; a job that depends on the whole array
# (afterok) runs `safeland eval merge` into study/study.csv and study/study.md, the same rows and
# table as one run of the whole study (docs/mission-evaluation.md; compare also writes
# study_frames.csv and study.html). Submitting again with the same arguments re-runs only the
# shards that are missing. --wait blocks until the merge has run (sbatch --wait).
# The nodes need the same safeland build and pipeline files at the same paths (a shared file system).
set -euo pipefail

if [ "${1:-}" = "--array-task" ]; then  # inside the job array: $2 = the study folder
  out=$2
  shards=$(cat "$out/study.shards")
  tool=$(cat "$out/study.tool")
  k=${SLURM_ARRAY_TASK_ID:?not inside a Slurm job array}
  final="$out/shard-$k-of-$shards.csv"
  [ -f "$final" ] && { echo "shard $k/$shards already written"; exit 0; }
  mapfile -d '' study < "$out/study.args"
  safeland=$(cat "$out/study.safeland")
  tmp="$out/.shard-$k-of-$shards.$SLURM_JOB_ID"
  rm -rf "$tmp" && mkdir -p "$tmp"
  # The exit codes that still mean a whole shard: eval-*: 1 is a mission ended in "error" or a
  # target missed, still rows of the study; compare: 1 is a runtime error (a scenario missing).
  status=0 ok=1 csv="$tmp/shard.csv"
  case "$tool" in
    eval-mission) "$safeland" eval-mission "${study[@]}" --shard "$k/$shards" -j 1 -q --csv "$csv" || status=$? ;;
    compare) csv="$tmp/out/compare.csv" ok=0
             "$safeland" compare "${study[@]}" --shard "$k/$shards" -q --out "$tmp/out" || status=$? ;;
    *) "$safeland" "$tool" "${study[@]}" --shard "$k/$shards" --csv "$csv" || status=$? ;;
  esac
  [ "$status" -le "$ok" ] || exit "$status"
  for suffix in .settings.json .units.jsonl; do
    if [ -f "$csv$suffix" ]; then mv "$csv$suffix" "$final$suffix"; fi
  done
  mv "$csv" "$final"  # last: a shard file exists only when it is whole
  rm -rf "$tmp"
  exit 0
fi

out="" shards="" tool=eval-mission safeland="$(cd "$(dirname "$0")/.." && pwd)/build/bin/safeland" wait_flag="" sbatch_args=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --shards) shards=$2; shift 2 ;;
    --tool) tool=$2; shift 2 ;;
    --safeland) safeland=$2; shift 2 ;;
    --wait) wait_flag=--wait; shift ;;
    --sbatch-args) sbatch_args=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "study-slurm: unknown option '$1' (the study's arguments go after --)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] && [ -n "$shards" ] && [ $# -gt 0 ] || { sed -n '2,16p' "$0" >&2; exit 2; }
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "study-slurm: --shards must be a positive number, got '$shards'" >&2; exit 2; }
case "$tool" in
  eval-mission) driver_sets="--csv -j --jobs" ;;
  eval-zones|eval-tracker) driver_sets="--csv" ;;
  compare) driver_sets="--out" ;;
  *) echo "study-slurm: --tool is eval-mission, eval-zones, eval-tracker or compare, not '$tool'" >&2; exit 2 ;;
esac
for a in "$@"; do
  for flag in --shard --resume --markdown --merge-shards $driver_sets; do
    [ "$a" != "$flag" ] || { echo "study-slurm: $a is set by this script; leave it out of the study's arguments" >&2; exit 2; }
  done
done
[ -x "$safeland" ] || { echo "study-slurm: $safeland is not an executable (give --safeland)" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
printf '%s\0' "$@" > "$out/study.args"
echo "$shards" > "$out/study.shards"
echo "$tool" > "$out/study.tool"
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
