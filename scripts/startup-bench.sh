#!/usr/bin/env bash
# Start-up time of one-image `safeland detect`, `safeland validate` and `safeland plugins` (issue 17,
# part 3), the runs of two builds or installs interleaved so that both see the same machine load:
#   scripts/startup-bench.sh OLD_DIR NEW_DIR [runs] [image]   # each DIR holds bin/safeland (a build or an install)
# Default 20 runs, image loveda/0_image.png (1024x1024 PNG) of the shared data, at 30 m (the terrain
# filter then works on a 0.1 m/px copy) and at 300 m (0.3 m/px: it works on the whole image). Prints
# per build and command the wall time median, quartiles, min and max in ms, the median CPU time
# (user + sys), and the new/old ratio of the medians. NEW_ENV="VAR=value ..." sets environment
# variables for the new side only (e.g. the same build twice, NEW_ENV=GLIBC_TUNABLES=glibc.malloc.hugetlb=1).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 OLD_DIR NEW_DIR [runs] [image]" >&2; exit 2; }
image=${4:-${SAFELAND_DATA_DIR:-../shared/data}/aerial_labelled/loveda/0_image.png}
[ -f "$image" ] || { echo "no $image" >&2; exit 2; }
python3 - "$1" "$2" "${3:-20}" "$image" "${NEW_ENV:-}" <<'PY'
import os, statistics, subprocess, sys, time
old, new, runs, image = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
new_env = dict(os.environ, **dict(item.split("=", 1) for item in sys.argv[5].split()))
commands = {
    "detect paper.yaml": ["detect", "configs/paper.yaml", "--image", image, "--altitude-m", "30", "--fx-px", "1000"],
    "detect paper_as_published.yaml": ["detect", "configs/paper_as_published.yaml", "--image", image, "--altitude-m", "30", "--fx-px", "1000"],
    "detect paper.yaml 300 m": ["detect", "configs/paper.yaml", "--image", image, "--altitude-m", "300", "--fx-px", "1000"],
    "validate paper.yaml": ["validate", "configs/paper.yaml"],
    "plugins": ["plugins"],
}
sides = ("old", "new")
wall = {(d, c): [] for d in sides for c in commands}
cpu = {k: [] for k in wall}
for _ in range(runs):
    for name, args in commands.items():
        for side in sides:
            d = old if side == "old" else new
            start = time.perf_counter()
            p = subprocess.Popen([os.path.join(d, "bin", "safeland")] + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 env=new_env if side == "new" else None)
            _, status, usage = os.wait4(p.pid, 0)
            wall[(side, name)].append(1000 * (time.perf_counter() - start))
            cpu[(side, name)].append(1000 * (usage.ru_utime + usage.ru_stime))
            if status != 0:
                sys.exit(f"{d}/bin/safeland {' '.join(args)}: exit status {status}")
print(f"{runs} runs each, interleaved; load average at the end: {' '.join(open('/proc/loadavg').read().split()[:3])}")
label = {"old": old, "new": new + (f" ({sys.argv[5]})" if sys.argv[5] else "")}
for name in commands:
    for side in sides:
        w = sorted(wall[(side, name)]); q = statistics.quantiles(w, n=4)
        print(f"{name:<32} {label[side]:<28} wall median {statistics.median(w):6.0f} ms (quartiles {q[0]:.0f}-{q[2]:.0f}, "
              f"min {w[0]:.0f}, max {w[-1]:.0f}), cpu median {statistics.median(cpu[(side, name)]):.0f} ms")
    print(f"{name:<32} new/old median ratio {statistics.median(wall[('new', name)]) / statistics.median(wall[('old', name)]):.2f}"
          f" (cpu {statistics.median(cpu[('new', name)]) / statistics.median(cpu[('old', name)]):.2f})")
PY
