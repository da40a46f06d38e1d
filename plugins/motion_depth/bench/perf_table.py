#!/usr/bin/env python3
"""Where motion_depth's time goes: perf samples inside MotionDepthFilter::filter attributed to its
steps (README.md, "Speed"). DIS has no exported symbols: a sample under libopencv_video that is not
LK tracking is DIS (its pyramid's resize included); otherwise the innermost frame naming a step wins.

  perf record --call-graph dwarf,16384 -F 400 -o pair.data build/bin/motion_depth_bench \
      --benchmark_filter='KeyframePair/0/640/2$' --benchmark_min_time=3
  plugins/motion_depth/bench/perf_table.py pair.data
"""
import subprocess, sys, collections, re
data = sys.argv[1]
cats = [  # (label, substring) checked leaf -> root; first hit wins
  ('goodFeaturesToTrack', 'goodFeaturesToTrack'), ('LK tracking', 'calcOpticalFlowPyrLK'), ('LK tracking', 'buildOpticalFlowPyramid'),
  ('findHomography (RANSAC)', 'findHomography'), ('ORB', 'ORB'), ('ORB', 'BFMatcher'), ('ORB', 'knnMatch'),
  ('warpPerspective', 'warpPerspective'), ('Sobel', 'Sobel'), ('medianBlur', 'medianBlur'),
  ('cvtColor', 'cvtColor'), ('resize', 'cv::resize'), ('ground residual fit', 'fitGroundResidual'), ('parallax axis', 'parallaxAxis'),
  ('map update', 'updateMap'), ('render from map', 'renderFromMap'), ('keyframe copy', 'keepKey'),
  ('compare/setTo/copy (mask ops)', 'cv::compare'), ('compare/setTo/copy (mask ops)', 'setTo'), ('compare/setTo/copy (mask ops)', 'copyTo'),
  ('validMask', 'validMask'),
  ('depthFromParallax per-pixel loops', 'depthFromParallax'), ('filter() other', 'MotionDepthFilter::filter'),
]
out = subprocess.run(['perf', 'script', '-i', data, '-F', 'ip,sym,dso'], capture_output=True, text=True).stdout
counts = collections.Counter(); total = 0
for block in out.split('\n\n'):
    frames = [l.strip() for l in block.strip().split('\n') if l.strip()]
    if not any('MotionDepthFilter::filter' in f for f in frames): continue
    total += 1
    label = None
    if any('libopencv_video' in f for f in frames) and not any('calcOpticalFlowPyrLK' in f or 'buildOpticalFlowPyramid' in f for f in frames):
        label = 'DIS flow'  # DIS has no exported symbols (its pyramid's resize included)
    for f in ([] if label else frames):  # leaf first
        for lab, key in cats:
            if key in f: label = lab; break
        if label: break
    if label in (None, 'depthFromParallax per-pixel loops') and any('libopencv_video' in f for f in frames):
        label = 'DIS flow'  # DIS has no exported symbols; LK and the pyramid are named above
    counts[label or '?'] += 1
for lab, n in counts.most_common():
    print(f'| {lab} | {100.0*n/total:.1f} % |')
print(f'samples inside filter(): {total}')
