# The paper's perception with the occupancy-interval decision (predicted occupancy intervals of every
# moving object must be disjoint from the drone's descent interval, and the landing disc free now),
# default dynamic scenario, closed loop.
#
#   safeland run configs/occupancy_interval.yaml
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
    plugin: safeland.decision.occupancy_interval
    params: {safety_radius_m: 2.5}
    inputs: {frame: camera.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log:
    plugin: safeland.sink.jsonl
  video:
    plugin: safeland.sink.overlay_video
