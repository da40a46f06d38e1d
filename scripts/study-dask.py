#!/usr/bin/python3
"""Run a `safeland eval-mission` study (or eval-zones, eval-tracker table2, compare) on a Dask distributed cluster.

    scripts/study-dask.py --scheduler tcp://HOST:8786 --out study/ --shards 40 \\
        -- configs/paper.yaml configs/occupancy_interval.yaml -n 200 --render-scale 0.5 --fps 10
    scripts/study-dask.py --scheduler tcp://HOST:8786 --out study/ --shards 3 --tool compare \\
        -- configs/compare_detectors.yaml --scenario a.yaml --scenario b.yaml --scenario c.yaml

Everything after `--` is the tool's command line of the study (`--tool`: eval-mission, the
default; eval-zones; eval-tracker, whose arguments then start with `table2`; compare). The study
is cut into `--shards` N units, each `<tool> ... --shard K/N` (eval-mission with `-j 1`), run by
the C++ tool as a subprocess on a worker (one thread per unit). A unit's output comes back through
its task (its CSV, settings and journal); only this driver writes, so a unit retried after a
worker died is written once: `study/shard-K-of-N.csv` (and its `.settings.json`, `.units.jsonl`).
Restarted with the same arguments, the driver skips the shards already written. At the end it runs
`safeland eval merge`, which writes `study/study.csv` and `study/study.md`: the rows and table one
run of the whole study gives (compare: also `study/study_frames.csv` and `study/study.html`).

Workers need the same safeland build and pipeline files at the same paths (a shared file system,
or the same checkout on every machine). A worker's subprocess dies with the worker
(PR_SET_PDEATHSIG), so no orphaned mission keeps a core busy.
"""
import argparse
import ctypes
import os
import signal
import subprocess
import sys
import tempfile

DEFAULT_SAFELAND = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build", "bin", "safeland")


def _die_with_parent():
    # PR_SET_PDEATHSIG (1): the kernel sends SIGKILL to the mission when the worker thread that
    # started it exits, as it does when the worker process dies.
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)


# Per tool: the arguments the driver adds, the option naming the shard's output, and the exit codes
# that still mean a whole shard (eval-*: 1 is a mission ended in "error" or a target missed, still
# rows of the study; compare: 1 is a runtime error, whose scenario is missing from the journal).
TOOLS = {
    "eval-mission": {"args": ["-j", "1", "-q"], "output": "--csv", "ok": (0, 1), "driver_sets": ["-j", "--jobs"]},
    "eval-zones": {"args": [], "output": "--csv", "ok": (0, 1), "driver_sets": []},
    "eval-tracker": {"args": [], "output": "--csv", "ok": (0, 1), "driver_sets": []},
    "compare": {"args": ["-q"], "output": "--out", "ok": (0,), "driver_sets": []},
}
# Beside a study's CSV: what a shard returns and the driver writes (the CSV itself last).
SUFFIXES = (".settings.json", ".units.jsonl", "")


def run_shard(safeland, tool, study_args, shard, shards, cwd):
    """One unit on a worker: returns ({suffix: text} of shard K/N's output, stderr tail)."""
    spec = TOOLS[tool]
    with tempfile.TemporaryDirectory(prefix="safeland-shard-") as tmp:
        # compare writes a folder (--out DIR), whose study CSV is DIR/compare.csv.
        output = os.path.join(tmp, "out") if spec["output"] == "--out" else os.path.join(tmp, "shard.csv")
        csv_path = os.path.join(output, "compare.csv") if spec["output"] == "--out" else output
        cmd = [safeland, tool, *study_args, "--shard", f"{shard}/{shards}", *spec["args"], spec["output"], output]
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, preexec_fn=_die_with_parent)
        if proc.returncode not in spec["ok"] or not os.path.exists(csv_path):
            raise RuntimeError(f"shard {shard}/{shards}: {tool} exit {proc.returncode}: {proc.stderr[-2000:]}")
        files = {}
        for suffix in SUFFIXES:
            if os.path.exists(csv_path + suffix):
                with open(csv_path + suffix) as f:
                    files[suffix] = f.read()
        return files, proc.stderr[-500:]


def write_whole(path, text):
    tmp = path + ".partial"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def progress(done, total, note):
    width = 30
    filled = width * done // max(total, 1)
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} shards  {note}", end="", file=sys.stderr, flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("--scheduler", required=True, help="Dask scheduler address, e.g. tcp://127.0.0.1:8786")
    parser.add_argument("--out", required=True, help="folder for the shard files and the merged study")
    parser.add_argument("--shards", type=int, required=True, help="units the study is cut into (each a few seeds: a process starts in about 0.5 s)")
    parser.add_argument("--safeland", default=DEFAULT_SAFELAND, help="the safeland CLI, at the same path on every worker")
    parser.add_argument("--retries", type=int, default=3, help="times a unit is retried after its task failed")
    parser.add_argument("--tool", choices=sorted(TOOLS), default="eval-mission",
                        help="the study's tool (eval-tracker: the arguments start with table2)")
    parser.add_argument("study", nargs=argparse.REMAINDER, help="-- then the tool's arguments of the study")
    args = parser.parse_args()
    study = args.study[1:] if args.study[:1] == ["--"] else args.study
    if not study:
        parser.error(f"give the study's {args.tool} arguments after --")
    if args.shards < 1:
        parser.error("--shards must be at least 1")
    for flag in ("--shard", "--resume", "--markdown", "--merge-shards", TOOLS[args.tool]["output"], *TOOLS[args.tool]["driver_sets"]):
        if flag in study:
            parser.error(f"{flag} is set by the driver; leave it out of the study's arguments")
    safeland = os.path.abspath(args.safeland)
    os.makedirs(args.out, exist_ok=True)
    shard_path = lambda k: os.path.join(args.out, f"shard-{k}-of-{args.shards}.csv")

    from distributed import Client, as_completed  # Debian's python3-distributed

    todo = [k for k in range(1, args.shards + 1) if not os.path.exists(shard_path(k))]
    if len(todo) < args.shards:
        print(f"{args.shards - len(todo)} of {args.shards} shards already in {args.out}: flying the other {len(todo)}", file=sys.stderr)
    client = Client(args.scheduler)
    cwd = os.getcwd()
    futures = {client.submit(run_shard, safeland, args.tool, study, k, args.shards, cwd, key=f"safeland-shard-{k}-of-{args.shards}",
                             retries=args.retries, pure=False): k for k in todo}
    done = args.shards - len(todo)
    failed = []
    progress(done, args.shards, "")
    for future in as_completed(futures):
        k = futures[future]
        try:
            files, _ = future.result()
        except Exception as e:  # the unit failed on every retry
            failed.append(f"shard {k}: {e}")
            continue
        # Settings and journal first, the CSV last: a shard file exists only when it is whole.
        for suffix in SUFFIXES:
            if suffix in files:
                write_whole(shard_path(k) + suffix, files[suffix])
        done += 1
        progress(done, args.shards, f"shard {k} written")
    print(file=sys.stderr)
    client.close()
    if failed:
        print("error: " + "\n".join(failed), file=sys.stderr)
        return 1
    merged = subprocess.run([safeland, "eval", "merge", *[shard_path(k) for k in range(1, args.shards + 1)],
                             "--csv", os.path.join(args.out, "study.csv"), "--markdown", os.path.join(args.out, "study.md")])
    return merged.returncode


if __name__ == "__main__":
    sys.exit(main())
