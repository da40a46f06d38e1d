# The paper's pipeline at a small resolution, for the log-schema test (tests/CMakeLists.txt).
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: ../../configs/scenarios/dynamic.yaml, seed: 1, width_px: 320, height_px: 180, fx_px: 250}
    inputs: {feedback: mission.decision}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  tracks:
    plugin: safeland.tracker.motion
    inputs: {frame: camera.frame}
  below:
    plugin: safeland.occupancy.quadrant_grid
    inputs: {frame: camera.frame, zones: zones.zones}
  mission:
    plugin: safeland.decision.eta_gap
    inputs: {frame: camera.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log:
    plugin: safeland.sink.jsonl
