# Detector comparison: the paper's Canny detector (as published: `canny`; with the plugin's defaults,
# i.e. 3x3 pre-blur, depth cross-check and edge guard: `canny_default`; and a variant working at a
# fixed ground resolution with blur and margin: `canny_coarse`), the depth-grid detector and the
# plane-fit detector, all on exactly the same simulated frames, scored against the simulator's
# ground truth.
#
#   safeland compare configs/compare_detectors.yaml --out out/compare
#   safeland compare configs/compare_detectors.yaml --scenario configs/scenarios/urban.yaml --scenario configs/scenarios/suburban.yaml
#
# Writes out/compare/compare.csv, compare_frames.csv and compare.html (open it in any browser; it
# needs no network). Metrics are defined in docs/compare.md.
#
# The drone flies a straight diagonal survey line 10 m over the rural scene at 2 m/s (no decision stage: the
# simulator follows its script, so the flight is the same whatever the detectors find) over a pole,
# the dirt track, a tree and the end of a person's walk. 5 frames/s for 25 s, at half resolution (640 x 360,
# same field of view). The height matters: the simulated stereo depth has sigma = 0.001 z^2, 0.9 m at
# 30 m, where the depth detectors (PX4-like std-dev <= 0.2 m, Auterion-like spread <= 0.1 m) find
# nothing; at 10 m it is 0.1 m. Try `--set camera.start_height_m=30` to see that.
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params:
      scenario: scenarios/rural.yaml
      seed: 1
      fps: 5
      render_scale: 0.5
      max_duration_s: 25
      control: script
      start_height_m: 10
      set: "drone.start_m.0=-25;drone.start_m.1=18;drone.script=[{until_s: 1, mode: hover}, {mode: velocity, velocity_mps: [1.51, -1.31, 0]}]"
  canny:                 # the paper's Stage 1 as published: bare Canny, image only, unbiased radius
    plugin: safeland.detector.canny_plz
    params: {blur_ksize_px: 0, depth_check_m: 0, edge_guard: false}
    inputs: {frame: camera.frame}
  canny_default:         # the plugin's defaults: 3x3 pre-blur, depth cross-check, edge guard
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
