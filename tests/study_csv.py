"""What the cluster study tests share (study_dask_test.py, study_slurm_test.py)."""
import csv
import os

COMPARE_PIPELINE = ("schema_version: 1\nstages:\n  camera:\n    plugin: safeland.source.sim_scene\n"
                    "    params: {render_scale: 0.2, ground_m_per_px: 0.2, fps: 10, control: script, start_height_m: 10}\n"
                    "  canny:\n    plugin: safeland.detector.canny_plz\n    inputs: {frame: camera.frame}\n")


def compare_study(work, configs):
    """A small `safeland compare` study (three scenarios of 2 small frames, one detector): its arguments."""
    pipeline = os.path.join(work, "compare.yaml")
    with open(pipeline, "w") as f:
        f.write(COMPARE_PIPELINE)
    args = [pipeline, "--max-frames", "2"]
    for name in ("rural", "urban", "suburban"):
        args += ["--scenario", os.path.join(configs, "scenarios", name + ".yaml")]
    return args


def without_timings(path):
    """A compare CSV's rows without its latency columns (measured anew by every run)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, name in enumerate(rows[0]) if not name.startswith("latency_")]
    return [[row[i] for i in keep] for row in rows]
