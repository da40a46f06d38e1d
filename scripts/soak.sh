#!/usr/bin/env bash
# Soak: one long `safeland run` of the paper pipeline (configs/paper.yaml) on the simulator at
# reduced resolution, sampling the process's resident memory over time, and reporting how much it
# grew after warm-up (issue 16 item 8).
#
#   scripts/soak.sh [FRAMES] [OUT_DIR]        default 1000000 frames into build/soak/
#
# Environment: SAFELAND_BIN (default build/bin/safeland), SOAK_SAMPLE_S (seconds between samples,
# default 5), SOAK_WARMUP_FRAMES (default 10 % of FRAMES, at least 1000), SOAK_SCALE (the
# simulator's render_scale, default 0.5 = 640x360), SOAK_THREADS (graph threads, default 1).
#
# The drone hovers (the simulator's `control: script` with no script: the decision is computed every
# frame but not flown), so every frame goes through every stage with the scenario's people,
# cyclist and cars passing below for as long as the run lasts; a mission that lands would end the
# stream after a few hundred frames. The video sink writes no video (`video.video=false`: a
# 1e6-frame video is not what is soaked), only a snapshot on frame 0 (`snapshot_every` = FRAMES;
# the sink refuses to have nothing to write); frames.jsonl is written as in any run.
#
# Output: OUT_DIR/rss.tsv (elapsed s, frames done, VmRSS kB, VmHWM kB), OUT_DIR/run.log (the run's
# progress and summary), and a report on stdout: RSS at the end of warm-up, at the end, the growth
# between them (total and per 100k frames), the peak (VmHWM), frames per second.
set -euo pipefail
cd "$(dirname "$0")/.."

frames=${1:-1000000}
out=${2:-build/soak}
bin=${SAFELAND_BIN:-build/bin/safeland}
sample_s=${SOAK_SAMPLE_S:-5}
warmup=${SOAK_WARMUP_FRAMES:-$(( frames / 10 > 1000 ? frames / 10 : 1000 ))}
scale=${SOAK_SCALE:-0.5}
threads=${SOAK_THREADS:-1}

[ -x "$bin" ] || { echo "soak: $bin not found (scripts/setup.sh builds it)" >&2; exit 2; }
case "$frames" in ''|*[!0-9]*) echo "soak: FRAMES must be a whole number, got '$frames'" >&2; exit 2;; esac
rm -rf "$out/run"
mkdir -p "$out"
# Simulated time for FRAMES frames at the scenario's 30 fps, with a margin; the frame count is
# what ends the run (--max-frames).
duration_s=$(( frames / 30 + 60 ))

"$bin" run configs/paper.yaml --out "$out/run" --max-frames "$frames" --threads "$threads" \
  --set camera.render_scale="$scale" --set camera.control=script --set camera.max_duration_s="$duration_s" \
  --set video.video=false --set video.snapshot_every="$frames" >"$out/run.log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true' INT TERM

start=$(date +%s)
echo -e "elapsed_s\tframes\tvm_rss_kb\tvm_hwm_kb" >"$out/rss.tsv"
# Frames done: the last progress line of the run ("frame N/M | ..." every 5 s when stderr is no tty).
frames_done() { grep -o '^frame [0-9]*' "$out/run.log" 2>/dev/null | tail -1 | cut -d' ' -f2 || true; }
while kill -0 "$pid" 2>/dev/null; do
  status=/proc/$pid/status
  rss=$(awk '/^VmRSS:/ {print $2}' "$status" 2>/dev/null || true)
  hwm=$(awk '/^VmHWM:/ {print $2}' "$status" 2>/dev/null || true)
  [ -n "$rss" ] && echo -e "$(( $(date +%s) - start ))\t$(frames_done)\t$rss\t$hwm" >>"$out/rss.tsv"
  sleep "$sample_s"
done
rc=0; wait "$pid" || rc=$?
elapsed=$(( $(date +%s) - start ))

python3 - "$out/rss.tsv" "$warmup" "$frames" "$elapsed" "$rc" "$out/run.log" <<'EOF'
import sys
path, warmup, frames, elapsed, rc, log = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
rows = []
for line in open(path).read().splitlines()[1:]:
    t, f, rss, hwm = line.split("\t")
    if f: rows.append((int(t), int(f), int(rss), int(hwm)))
summary = [l for l in open(log).read().splitlines() if " frames in " in l]
print(f"soak: exit code {rc}; {summary[-1] if summary else 'no summary line (see ' + log + ')'}")
after = [r for r in rows if r[1] >= warmup]
if len(after) < 2:
    print(f"soak: fewer than two samples after the warm-up of {warmup} frames: no growth figure"); sys.exit(1 if rc else 0)
w, e = after[0], after[-1]
growth_kb = e[2] - w[2]
span = max(1, e[1] - w[1])
print(f"soak: {e[1]} frames in {elapsed} s ({e[1] / max(1, elapsed):.1f} frames/s), {len(rows)} samples")
print(f"soak: VmRSS {w[2] / 1024:.1f} MiB at frame {w[1]} (end of warm-up), {e[2] / 1024:.1f} MiB at frame {e[1]}: "
      f"growth {growth_kb / 1024:+.1f} MiB ({growth_kb / 1024 * 100000 / span:+.2f} MiB per 100k frames)")
print(f"soak: VmRSS after warm-up min {min(r[2] for r in after) / 1024:.1f} / max {max(r[2] for r in after) / 1024:.1f} MiB; "
      f"peak VmHWM {max(r[3] for r in rows) / 1024:.1f} MiB")
sys.exit(1 if rc else 0)
EOF
