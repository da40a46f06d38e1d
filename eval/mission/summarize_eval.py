#!/usr/bin/env python3
"""Summarize a `safeland eval-mission --csv` file over the seeds that every pipeline finished
(a paired comparison), why the unsafe touchdowns happened (what the camera and the tracker saw of
the moving object that came closest), and the list of non-safe missions.

    python3 eval/mission/summarize_eval.py mission-eval.csv
"""
import csv
import statistics
import sys
from collections import defaultdict

rows = list(csv.DictReader(open(sys.argv[1])))
by_pipe = defaultdict(dict)
for r in rows:
    by_pipe[r["pipeline"]][int(r["seed"])] = r
pipes = list(by_pipe)
common = sorted(set.intersection(*(set(v) for v in by_pipe.values()))) if pipes else []
print("Seeds finished by every pipeline: %d (%s..%s)\n" % (len(common), common[0] if common else "-", common[-1] if common else "-"))
print("| pipeline | scenarios | safe landings | unsafe touchdowns | aborts | not landed | mean time to land | median | min closest object, final descent (truth) |")
print("|---|---|---|---|---|---|---|---|---|")
for p in pipes:
    rs = [by_pipe[p][s] for s in common]
    n = len(rs)
    count = lambda o: sum(1 for r in rs if r["outcome"] == o)
    times = [float(r["time_to_land_s"]) for r in rs if r["outcome"] in ("safe", "unsafe")]
    closest = [float(r["closest_final_m"]) for r in rs if r["outcome"] in ("safe", "unsafe")]
    print("| %s | %d | %d (%.1f %%) | %d | %d | %d | %.1f s | %.1f s | %s |" % (
        p, n, count("safe"), 100.0 * count("safe") / n if n else 0, count("unsafe"), count("abort"), count("not_landed"),
        statistics.mean(times) if times else float("nan"), statistics.median(times) if times else float("nan"),
        ("%.2f m" % min(closest)) if closest else "-"))
print("\nMissions that were not safe:\n")
for p in pipes:
    for s in common:
        r = by_pipe[p][s]
        if r["outcome"] != "safe":
            why = r["unsafe_why"] or r["result"][:160]
            print("- %s seed %d: %s (%s)" % (p, s, r["outcome"], why))

def cause(r):
    """What perception knew of the moving object that came closest (ground-truth diagnosis)."""
    # A moving object within the scoring's safety radius (2 m by default), also when the
    # simulator's footprint check reported it first; otherwise a static obstacle or the free mask.
    if float(r["closest_final_m"]) >= 2.0:
        return "footprint not free at touchdown"
    if "threat_in_view_frames_mission" not in r:
        return "unknown (CSV without the diagnosis columns)"
    if int(r["threat_in_view_frames_mission"]) == 0:
        return "never inside the image during the mission"
    if int(r["threat_tracked_frames_mission"]) == 0:
        return "inside the image, never tracked"
    if int(r["threat_tracked_frames"]) == 0:
        return "tracked before the descent only"
    return "tracked during the descent (the rule cleared it)"

print("\nWhy the unsafe touchdowns happened (object that came closest, from the truth stream):\n")
causes = ["never inside the image during the mission", "inside the image, never tracked",
          "tracked before the descent only", "tracked during the descent (the rule cleared it)",
          "footprint not free at touchdown", "unknown (CSV without the diagnosis columns)"]
counts = {p: defaultdict(int) for p in pipes}
for p in pipes:
    for s in common:
        r = by_pipe[p][s]
        if r["outcome"] == "unsafe":
            counts[p][cause(r)] += 1
used = [c for c in causes if any(counts[p][c] for p in pipes)]
print("| cause | " + " | ".join(pipes) + " |")
print("|---|" + "---|" * len(pipes))
for c in used:
    print("| %s | %s |" % (c, " | ".join(str(counts[p][c]) for p in pipes)))
