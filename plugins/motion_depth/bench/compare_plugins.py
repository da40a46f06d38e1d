#!/usr/bin/env python3
"""Old against new motion_depth plugin in one session: the same benchmark binary is run with each
plugin folder first on SAFELAND_PLUGIN_PATH, alternating, ROUNDS times; prints the median CPU time
of each benchmark for both and their ratio (new / old). Interleaving is what makes the ratio
meaningful on a loaded machine (README.md, "Speed").

  plugins/motion_depth/bench/compare_plugins.py OLD_PLUGIN_DIR NEW_PLUGIN_DIR [--bench build/bin/motion_depth_bench]
      [--rounds 3] [--filter REGEX]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

parser = argparse.ArgumentParser()
parser.add_argument("old")
parser.add_argument("new")
parser.add_argument("--bench", default="build/bin/motion_depth_bench")
parser.add_argument("--rounds", type=int, default=3)
parser.add_argument("--filter", default="(KeyframePair|Frame)/[012]/640/2$")
args = parser.parse_args()

times = {"old": {}, "new": {}}  # name -> [cpu ms per run]
for round_index in range(args.rounds):
    for which in ("old", "new") if round_index % 2 == 0 else ("new", "old"):
        env = dict(os.environ, SAFELAND_PLUGIN_PATH=getattr(args, which))
        run = subprocess.run([args.bench, f"--benchmark_filter={args.filter}", "--benchmark_format=json"], env=env,
                             capture_output=True, text=True)
        if run.returncode != 0:
            sys.exit(f"{args.bench} failed ({which}): {run.stderr[-2000:]}")
        for b in json.loads(run.stdout)["benchmarks"]:
            if "error_message" in b:
                sys.exit(f"{b['name']} ({which}): {b['error_message']}")
            scale = {"ms": 1.0, "us": 1e-3, "ns": 1e-6, "s": 1e3}[b["time_unit"]]
            cpu_ms = b["cpu_time"] * scale
            if "ms_per_frame" in b:  # the pass: its counter is the mean per frame (wall); CPU per frame from the total
                cpu_ms /= 18.0
            times[which].setdefault(f"{b['name']} ({b.get('label', '')})", []).append(cpu_ms)

print(f"{args.rounds} rounds, old and new alternating; CPU ms (median), per frame for BM_MotionDepthFrame")
print("| benchmark | old [ms] | new [ms] | new / old |")
print("|---|---|---|---|")
for name, old in times["old"].items():
    new = times["new"].get(name, [])
    if not new:
        continue
    o, n = statistics.median(old), statistics.median(new)
    print(f"| {name} | {o:.2f} | {n:.2f} | {n / o:.2f} |")
