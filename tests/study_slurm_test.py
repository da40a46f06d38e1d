#!/usr/bin/python3
"""A mission study on a real single-node Slurm cluster started here (munged, slurmctld and slurmd on
this machine, in a temporary folder, on free ports): scripts/study-slurm.sh submits the job array and
the merge; the merged study must equal, byte for byte, one `safeland eval-mission` run of the same
study on this machine. Then a `safeland compare` study through `--tool compare`, whose merged CSVs
must equal one local run's in every non-timing column.

    tests/study_slurm_test.py SAFELAND_CLI CONFIG_DIR
Exit 77 (skipped) when slurm-wlm or munge is not installed, or when not run as root (the daemons
need it).
"""
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import study_csv

SKIP = 77


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    safeland, configs = sys.argv[1], sys.argv[2]
    tools = ["munged", "mungekey", "slurmctld", "slurmd", "sbatch", "sinfo"]
    missing = [t for t in tools if not (shutil.which(t) or os.path.exists(f"/usr/sbin/{t}"))]
    if missing:
        print(f"skipped: {', '.join(missing)} not installed (scripts/setup.sh installs slurm-wlm and munge where it can)")
        return SKIP
    if os.geteuid() != 0:
        print("skipped: a throwaway Slurm cluster needs root for slurmd")
        return SKIP
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts", "study-slurm.sh")
    study = [os.path.join(configs, "paper.yaml"), "-n", "3", "--render-scale", "0.25", "--fps", "10"]
    work = tempfile.mkdtemp(prefix="safeland-slurm-test-")
    env = dict(os.environ, SLURM_CONF=f"{work}/slurm.conf")
    daemons = []
    sbin = lambda t: shutil.which(t) or f"/usr/sbin/{t}"
    try:
        ref = subprocess.run([safeland, "eval-mission", *study, "-j", "1", "-q", "--csv", f"{work}/ref.csv",
                              "--markdown", f"{work}/ref.md"], capture_output=True, text=True)
        assert ref.returncode == 0, ref.stderr

        for d in ("state", "spool", "munge"):
            os.makedirs(f"{work}/{d}")
        subprocess.run([sbin("mungekey"), "-c", "-k", f"{work}/munge/munge.key"], check=True)
        os.chmod(f"{work}/munge/munge.key", 0o600)
        socket_path = f"{work}/munge/munge.socket"
        subprocess.run([sbin("munged"), "--force", f"--key-file={work}/munge/munge.key", f"--socket={socket_path}",
                        f"--pid-file={work}/munge/munged.pid", f"--log-file={work}/munge/munged.log",
                        f"--seed-file={work}/munge/seed"], check=True)
        daemons.append(f"{work}/munge/munged.pid")
        host = socket.gethostname().split(".")[0]
        with open(f"{work}/slurm.conf", "w") as f:
            f.write(f"""ClusterName=safelandtest
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={socket_path}
CredType=cred/munge
StateSaveLocation={work}/state
SlurmdSpoolDir={work}/spool
SlurmctldPidFile={work}/slurmctld.pid
SlurmdPidFile={work}/slurmd.pid
SlurmctldPort={free_port()}
SlurmdPort={free_port()}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
SlurmctldLogFile={work}/slurmctld.log
SlurmdLogFile={work}/slurmd.log
NodeName={host} CPUs={os.cpu_count()} State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
""")
        for daemon, pid in (("slurmctld", "slurmctld.pid"), ("slurmd", "slurmd.pid")):
            subprocess.run([sbin(daemon), "-f", f"{work}/slurm.conf"], check=True, env=env)
            daemons.append(f"{work}/{pid}")
        for _ in range(100):  # until the node is up
            state = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True, env=env).stdout.strip()
            if state in ("idle", "mix", "alloc"):
                break
            time.sleep(0.2)
        assert state == "idle", f"the test cluster's node is '{state}': " + open(f"{work}/slurmd.log").read()[-1500:]

        out = f"{work}/study"
        run = subprocess.run([script, "--out", out, "--shards", "3", "--safeland", safeland, "--wait", "--", *study],
                             capture_output=True, text=True, env=env, timeout=900)
        assert run.returncode == 0, run.stdout + run.stderr
        for name in ("csv", "md"):
            got, want = open(f"{out}/study.{name}").read(), open(f"{work}/ref.{name}").read()
            assert got == want, f"study.{name} differs from the single-machine run:\n{got}\n---\n{want}"

        # A compare study in 2 tasks (--tool compare): its merged CSVs equal one local run's but for
        # the latencies (measured again).
        compare = study_csv.compare_study(work, configs)
        ref = subprocess.run([safeland, "compare", *compare, "-q", "--out", f"{work}/compare_ref"], capture_output=True, text=True)
        assert ref.returncode == 0, ref.stderr
        run = subprocess.run([script, "--out", f"{work}/compare", "--shards", "2", "--tool", "compare", "--safeland", safeland, "--wait",
                              "--", *compare], capture_output=True, text=True, env=env, timeout=900)
        assert run.returncode == 0, run.stdout + run.stderr
        for got, want in (("study.csv", "compare.csv"), ("study_frames.csv", "compare_frames.csv")):
            assert study_csv.without_timings(f"{work}/compare/{got}") == study_csv.without_timings(f"{work}/compare_ref/{want}"), got
        print("ok: a 3-task Slurm job array and its merge job give the single run's CSV and table; "
              "a compare study in 2 tasks gives the single run's CSVs but for its latencies")
        return 0
    finally:
        for pid_file in reversed(daemons):
            try:
                os.kill(int(open(pid_file).read()), 15)
            except (OSError, ValueError):
                pass
        time.sleep(0.5)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
