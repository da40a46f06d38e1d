# Detector comparison: the paper's Canny detector (as published, and a variant working at a fixed
# ground resolution with blur and margin), the depth-grid detector and the plane-fit detector, all on
# exactly the same simulated frames, scored against the simulator's ground truth.
#
#   safeland compare configs/compare_detectors.yaml --out out/compare
#   safeland compare configs/compare_detectors.yaml --scenario configs/scenarios/urban.yaml --scenario configs/scenarios/suburban.yaml
#
# Writes out/compare/compare.csv, compare_frames.csv and compare.html (open it in any browser; it
# needs no network). Metrics are defined in docs/compare.md.
#
# The drone flies a straight survey line over the rural scene at 30 m (no decision stage: the
# simulator follows its script), so the detectors see changing ground. 10 frames/s for 20 s, at half
# resolution (640 x 360, same field of view) to keep the run short.
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params:
      scenario: scenarios/rural.yaml
      seed: 1
      fps: 10
      render_scale: 0.5
      max_duration_s: 20
      control: script
      set: "drone.script=[{until_s: 1, mode: hover}, {mode: velocity, velocity_mps: [3, 1, 0]}]"
  canny:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  canny_coarse:
    plugin: safeland.detector.canny_plz
    params: {ground_resolution_m: 0.1, blur_ksize_px: 5, margin_m: 0.2}
    inputs: {frame: camera.frame}
  depth_grid:
    plugin: safeland.detector.depth_grid
    inputs: {frame: camera.frame}
  plane_fit:
    plugin: safeland.detector.plane_fit
    inputs: {frame: camera.frame}
  video:
    plugin: safeland.sink.overlay_video
    params: {file: compare.mp4, draw_truth: true}
