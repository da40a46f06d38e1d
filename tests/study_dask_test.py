#!/usr/bin/python3
"""A mission study on a real Dask cluster on 127.0.0.1: a scheduler and two single-threaded workers;
one worker is killed (SIGKILL) while it flies a unit. The merged study must equal, byte for byte,
one `safeland eval-mission` run of the same study on this machine, and the killed worker's mission
subprocess must die with it. Then a `safeland compare` study through `--tool compare`, whose merged
CSVs must equal one local run's in every non-timing column.

    tests/study_dask_test.py SAFELAND_CLI CONFIG_DIR
Exit 77 (skipped) when Debian's python3-distributed is not installed.
"""
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import study_csv

SKIP = 77


def alive(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            return not any(line.startswith("State:") and "Z" in line.split()[1] for line in f)
    except FileNotFoundError:
        return False


def children(pid):
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(p) for p in out]


def main():
    safeland, configs = sys.argv[1], sys.argv[2]
    try:
        import distributed  # noqa: F401
    except ImportError:
        print("skipped: python3-distributed is not installed (scripts/setup.sh installs it)")
        return SKIP
    dask = shutil.which("dask") or "/usr/bin/dask"
    driver = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts", "study-dask.py")
    study = [os.path.join(configs, "paper.yaml"), "-n", "6", "--render-scale", "0.25", "--fps", "10"]
    work = tempfile.mkdtemp(prefix="safeland-dask-test-")
    procs = []
    try:
        # The single-machine reference, one thread.
        ref = subprocess.run([safeland, "eval-mission", *study, "-j", "1", "-q", "--csv", f"{work}/ref.csv",
                              "--markdown", f"{work}/ref.md"], capture_output=True, text=True)
        assert ref.returncode == 0, ref.stderr

        scheduler_file = f"{work}/scheduler.json"
        log = open(f"{work}/cluster.log", "w")
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                       "--scheduler-file", scheduler_file], stdout=log, stderr=log))
        for _ in range(300):
            if os.path.exists(scheduler_file):
                break
            time.sleep(0.1)
        workers = [subprocess.Popen([dask, "worker", "--scheduler-file", scheduler_file, "--nthreads", "1", "--no-nanny",
                                     "--no-dashboard", "--host", "127.0.0.1"], stdout=log, stderr=log) for _ in range(2)]
        procs += workers
        out = f"{work}/study"
        drive = subprocess.Popen([driver, "--scheduler", _address(scheduler_file),
                                  "--out", out, "--shards", "6", "--safeland", safeland, "--", *study],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # Kill the first worker while it flies a unit (its eval-mission child is running).
        victim, orphans = workers[0], []
        deadline = time.time() + 120
        while time.time() < deadline and drive.poll() is None:
            orphans = [c for c in children(victim.pid) if "eval-mission" in open(f"/proc/{c}/cmdline").read()] if alive(victim.pid) else []
            if orphans:
                break
            time.sleep(0.05)
        assert orphans, "the first worker never ran a unit"
        victim.send_signal(signal.SIGKILL)
        victim.wait()
        time.sleep(1.0)
        still = [c for c in orphans if alive(c)]
        assert not still, f"the killed worker's mission processes {still} outlived it"

        stdout, stderr = drive.communicate(timeout=600)
        assert drive.returncode == 0, stderr
        for name in ("csv", "md"):
            got, want = open(f"{out}/study.{name}").read(), open(f"{work}/ref.{name}").read()
            assert got == want, f"study.{name} differs from the single-machine run:\n{got}\n---\n{want}"
        shard_files = sorted(f for f in os.listdir(out) if f.startswith("shard-") and f.endswith(".csv"))
        assert len(shard_files) == 6, shard_files

        # A compare study (three scenarios, two shards) on the surviving worker through --tool compare:
        # its merged CSVs equal one local run's but for the latencies (measured again).
        compare = study_csv.compare_study(work, configs)
        ref = subprocess.run([safeland, "compare", *compare, "-q", "--out", f"{work}/compare_ref"], capture_output=True, text=True)
        assert ref.returncode == 0, ref.stderr
        drive = subprocess.run([driver, "--scheduler", _address(scheduler_file), "--out", f"{work}/compare", "--shards", "2",
                                "--tool", "compare", "--safeland", safeland, "--", *compare], capture_output=True, text=True, timeout=600)
        assert drive.returncode == 0, drive.stderr
        for got, want in (("study.csv", "compare.csv"), ("study_frames.csv", "compare_frames.csv")):
            assert study_csv.without_timings(f"{work}/compare/{got}") == study_csv.without_timings(f"{work}/compare_ref/{want}"), got
        print("ok: 6 shards on 2 workers, one killed while it flew a unit; the merged study equals the single run; "
              "so does a compare study in 2 shards (--tool compare) but for its latencies")
        return 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(work, ignore_errors=True)


def _address(scheduler_file):
    import json
    for _ in range(100):  # the scheduler may still be writing it
        try:
            with open(scheduler_file) as f:
                return json.load(f)["address"]
        except (FileNotFoundError, ValueError):
            time.sleep(0.1)
    raise RuntimeError(f"{scheduler_file}: the scheduler wrote no address")


if __name__ == "__main__":
    sys.exit(main())
