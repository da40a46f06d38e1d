# The paper's setup without a depth camera: one downward camera and a range finder. Depth comes from
# the drone's own motion (safeland.filter.motion_depth: heights measured on keyframe pairs during the
# approach, kept in a ground map for the vertical descent), and the terrain filter checks the zones.
# Detectors and the occupancy stage read the motion-depth frame; the tracker reads the camera frame.
#
#   safeland run configs/camera_only.yaml
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: scenarios/dynamic.yaml, seed: 1, depth: 0}
    inputs: {feedback: mission.decision}
  parallax:
    plugin: safeland.filter.motion_depth
    params: {mode: replace, min_gradient: 2}   # weak texture measured too (plugins/motion_depth/README.md)
    inputs: {frame: camera.frame}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: parallax.frame}
  terrain:
    plugin: safeland.filter.terrain
    inputs: {frame: parallax.frame, zones: zones.zones}
  tracks:
    plugin: safeland.tracker.motion
    inputs: {frame: camera.frame}
  below:
    plugin: safeland.occupancy.quadrant_grid
    inputs: {frame: parallax.frame, zones: terrain.zones}
  mission:
    plugin: safeland.decision.eta_gap
    params: {clearance_s: 20}
    inputs: {frame: camera.frame, zones: terrain.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log:
    plugin: safeland.sink.jsonl
