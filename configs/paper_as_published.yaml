# The paper's method alone, as published (Singh et al.): Canny PLZ detector, motion tracker, 4-quadrant
# occupancy grid and the paper's ETA-gap rule (|T_x - T_d| > 20 s), flying the default dynamic scenario in
# closed loop. configs/paper.yaml is the same pipeline with safeland's terrain filter on the zones; keep
# this one to compare against the method as the paper describes it.
#
#   safeland run configs/paper_as_published.yaml
#
# The simulator follows the decision's setpoint (feedback = previous frame's decision). The run ends
# with one line: landed or not, where, after how long, the zone's area and the closest moving object
# the tracker saw during the descent. Decision parameters: plugins/decision/README.md.
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: scenarios/dynamic.yaml, seed: 1}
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
    params: {clearance_s: 20}
    inputs: {frame: camera.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log:
    plugin: safeland.sink.jsonl
  video:
    plugin: safeland.sink.overlay_video
