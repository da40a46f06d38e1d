#!/usr/bin/env bash
# Start-up time of `safeland validate` and a one-image `safeland detect` (issue 17, part 3), runs of
# two installs interleaved so that both see the same machine load:
#   cmake --install build --prefix /tmp/sl-new      # and another commit's build into /tmp/sl-old
#   scripts/startup-bench.sh /tmp/sl-old /tmp/sl-new [runs]
# Prints the median, min and max wall time and the median CPU time (user + sys) per install and command.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 PREFIX_A PREFIX_B [runs]" >&2; exit 2; }
a=$1 b=$2 runs=${3:-10}
image=${SAFELAND_DATA_DIR:-../shared/data}/aerial_labelled/loveda/0_image.png
[ -f "$image" ] || { echo "no $image" >&2; exit 2; }
times=$(mktemp)
trap 'rm -f "$times"' EXIT
for _ in $(seq "$runs"); do
  for prefix in "$a" "$b"; do
    /usr/bin/time -f "$prefix validate %e %U %S" "$prefix/bin/safeland" validate configs/paper.yaml > /dev/null 2>> "$times"
    /usr/bin/time -f "$prefix detect %e %U %S" "$prefix/bin/safeland" detect configs/paper.yaml --image "$image" \
      --altitude-m 300 --fx-px 1000 > /dev/null 2>> "$times"
  done
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$times" <<'PY'
import collections, statistics, sys
wall, cpu = collections.defaultdict(list), collections.defaultdict(list)
for line in open(sys.argv[1]):
    p = line.split()
    if len(p) == 5:
        wall[(p[0], p[1])].append(float(p[2])); cpu[(p[0], p[1])].append(float(p[3]) + float(p[4]))
for key in sorted(wall):
    w = wall[key]
    print(f"{key[0]:<24} {key[1]:<9} wall median {statistics.median(w):.2f} s (min {min(w):.2f}, max {max(w):.2f}), "
          f"cpu median {statistics.median(cpu[key]):.2f} s, n = {len(w)}")
PY
