#!/usr/bin/env bash
# Run libFuzzer targets of the fuzz build (scripts/setup.sh --fuzz; see docs/reliability.md#fuzzing).
#   scripts/fuzz.sh TARGET SECONDS [libFuzzer options...]   one target for SECONDS
#   scripts/fuzz.sh --all SECONDS                           every target in turn (the CI's short run)
#   scripts/fuzz.sh --list                                  the targets
# Each run starts from the committed seeds plus what earlier runs found (build-fuzz/fuzz/corpus/TARGET,
# the only folder written), with, when present, small files of the shared data as an extra read-only
# corpus ($SAFELAND_DATA_DIR, default ../shared/data; SAFELAND_FUZZ_SHARED=0 to leave it out).
# Prints the executions reached; a crash, a sanitizer report, a timeout or an out-of-memory fails
# (exit 1) and leaves the reproducer in build-fuzz/fuzz/artifacts/TARGET/. Totals per target
# accumulate in build-fuzz/fuzz/history.tsv. One fuzzer process at a time (the machine is shared).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${SAFELAND_FUZZ_BUILD_DIR:-build-fuzz}
list="$build/fuzz-targets.txt"
if [ ! -f "$list" ]; then
  echo "fuzz.sh: $list not found: build the fuzz targets first (scripts/setup.sh --fuzz)" >&2
  exit 2
fi
usage() { sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[ $# -ge 1 ] || usage
if [ "$1" = "--list" ]; then cut -d' ' -f1 "$list"; exit 0; fi
[ $# -ge 2 ] || usage
[[ "$2" =~ ^[0-9]+$ ]] || { echo "fuzz.sh: SECONDS must be a whole number, got '$2'" >&2; exit 2; }
if [ "$1" = "--all" ]; then
  status=0
  for t in $(cut -d' ' -f1 "$list"); do "$0" "$t" "$2" || status=1; done
  exit $status
fi
target=$1 seconds=$2
shift 2
line=$(awk -v t="$target" '$1 == t' "$list")
if [ -z "$line" ]; then
  echo "fuzz.sh: no fuzz target '$target' (targets: $(cut -d' ' -f1 "$list" | tr '\n' ' '))" >&2
  exit 2
fi
read -r _ binary corpora dict <<<"$line"
work="$build/fuzz/corpus/$target"
artifacts="$build/fuzz/artifacts/$target"
logs="$build/fuzz/logs"
mkdir -p "$work" "$artifacts" "$logs"
IFS=: read -r -a seed_dirs <<<"$corpora"

# Small files of the shared data that fit the target, linked into a scratch folder (read-only use).
shared=()
data_dir=${SAFELAND_DATA_DIR:-../shared/data}
if [ "${SAFELAND_FUZZ_SHARED:-1}" != 0 ] && [ -d "$data_dir" ]; then
  case "$target" in
    telemetry_csv_fuzz) pattern='.*\.csv' size=-1024k ;;
    image_decode_fuzz) pattern='.*\.\(png\|jpg\|jpeg\|bmp\|tif\|tiff\)' size=-256k ;;
    *) pattern='' ;;
  esac
  if [ -n "$pattern" ]; then
    scratch="$build/fuzz/shared-seeds/$target"
    rm -rf "$scratch" && mkdir -p "$scratch"
    find -L "$data_dir" -type f -iregex "$pattern" -size "$size" 2>/dev/null | head -n 300 |
      while read -r f; do ln -s "$(realpath "$f")" "$scratch/$(echo "$f" | md5sum | cut -c1-16)"; done
    [ -n "$(ls -A "$scratch")" ] && shared=("$scratch")
  fi
fi

options=(-max_total_time="$seconds" -print_final_stats=1 -timeout=30 -rss_limit_mb=3072 -max_len=65536
         -artifact_prefix="$artifacts/")
[ "$dict" != "-" ] && options+=(-dict="$dict")
log="$logs/$target.log"
echo "fuzz.sh: $target for $seconds s (seeds: ${seed_dirs[*]} ${shared[*]:-}; log: $log)"
# Leaks are checked (libFuzzer's -detect_leaks); UBSan reports abort the run like ASan's.
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
set +e
"$binary" "${options[@]}" "$@" "$work" "${seed_dirs[@]}" "${shared[@]}" >"$log" 2>&1
rc=$?
set -e
execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
units=$(ls "$work" | wc -l)
printf '%s\t%s\t%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$target" "$seconds" "${execs:-0}" "$rc" >>"$build/fuzz/history.tsv"
total=$(awk -F'\t' -v t="$target" '$2 == t { n += $4 } END { print n + 0 }' "$build/fuzz/history.tsv")
if [ $rc -ne 0 ]; then
  echo "fuzz.sh: $target FAILED (exit $rc) after ${execs:-?} executions; reproducer in $artifacts/:" >&2
  ls -t "$artifacts" | head -n 3 >&2
  grep -m 1 -A 25 -E "ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error|fuzz invariant broken|==ERROR" "$log" >&2 || tail -n 40 "$log" >&2
  exit 1
fi
echo "fuzz.sh: $target: ${execs:-0} executions in $seconds s (${rate:-?}/s), corpus $units inputs, no crash; $total executions in all runs so far"
