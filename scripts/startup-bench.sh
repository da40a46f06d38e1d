#!/usr/bin/env bash
# Start-up time of one-image `safeland detect`, `safeland validate` and `safeland plugins` (issue 17,
# part 3), the runs of two builds or installs interleaved so that both see the same machine load:
#   scripts/startup-bench.sh OLD_DIR NEW_DIR [runs] [image]   # each DIR holds bin/safeland (a build or an install)
# Default 20 runs, image loveda/0_image.png (1024x1024 PNG) of the shared data. Prints per build and
# command the wall time median, quartiles, min and max in ms, the median CPU time (user + sys), and
# the new/old ratio of the medians.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 OLD_DIR NEW_DIR [runs] [image]" >&2; exit 2; }
image=${4:-${SAFELAND_DATA_DIR:-../shared/data}/aerial_labelled/loveda/0_image.png}
[ -f "$image" ] || { echo "no $image" >&2; exit 2; }
python3 - "$1" "$2" "${3:-20}" "$image" <<'PY'
import os, statistics, subprocess, sys, time
old, new, runs, image = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
commands = {
    "detect paper.yaml": ["detect", "configs/paper.yaml", "--image", image, "--altitude-m", "30", "--fx-px", "1000"],
    "detect paper_as_published.yaml": ["detect", "configs/paper_as_published.yaml", "--image", image, "--altitude-m", "30", "--fx-px", "1000"],
    "validate paper.yaml": ["validate", "configs/paper.yaml"],
    "plugins": ["plugins"],
}
wall = {(d, c): [] for d in (old, new) for c in commands}
cpu = {k: [] for k in wall}
for _ in range(runs):
    for name, args in commands.items():
        for d in (old, new):
            start = time.perf_counter()
            p = subprocess.Popen([os.path.join(d, "bin", "safeland")] + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            _, status, usage = os.wait4(p.pid, 0)
            wall[(d, name)].append(1000 * (time.perf_counter() - start))
            cpu[(d, name)].append(1000 * (usage.ru_utime + usage.ru_stime))
            if status != 0:
                sys.exit(f"{d}/bin/safeland {' '.join(args)}: exit status {status}")
print(f"{runs} runs each, interleaved; load average at the end: {' '.join(open('/proc/loadavg').read().split()[:3])}")
for name in commands:
    for d in (old, new):
        w = sorted(wall[(d, name)]); q = statistics.quantiles(w, n=4)
        print(f"{name:<32} {d:<28} wall median {statistics.median(w):6.0f} ms (quartiles {q[0]:.0f}-{q[2]:.0f}, "
              f"min {w[0]:.0f}, max {w[-1]:.0f}), cpu median {statistics.median(cpu[(d, name)]):.0f} ms")
    print(f"{name:<32} new/old median ratio {statistics.median(wall[(new, name)]) / statistics.median(wall[(old, name)]):.2f}")
PY
