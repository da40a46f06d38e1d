# configs/occupancy_interval.yaml with a 150-degree fisheye camera (issue 18): the simulator renders
# the lens exactly (Kannala-Brandt, cv::fisheye), safeland.filter.undistort remaps every frame to a
# 120-degree virtual nadir pinhole, and every later stage reads that frame, so metres per pixel are
# H / fx everywhere in it. The wider view sees walkers and cars on the approach that the default
# 65 x 40 degree camera never sees (docs/mission-evaluation.md, "A fisheye camera").
#
#   safeland run configs/occupancy_interval_fisheye.yaml
#   safeland eval-mission configs/occupancy_interval.yaml configs/occupancy_interval_fisheye.yaml -n 200 --render-scale 0.5 --fps 10
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: scenarios/dynamic.yaml, seed: 1, camera_model: fisheye, hfov_deg: 150}
    inputs: {feedback: mission.decision}
  rectify:
    plugin: safeland.filter.undistort
    params: {hfov_deg: 120}
    inputs: {frame: camera.frame}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: rectify.frame}
  tracks:
    plugin: safeland.tracker.motion
    inputs: {frame: rectify.frame}
  below:
    plugin: safeland.occupancy.quadrant_grid
    inputs: {frame: rectify.frame, zones: zones.zones}
  mission:
    plugin: safeland.decision.occupancy_interval
    params: {safety_radius_m: 2.5}
    inputs: {frame: rectify.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log:
    plugin: safeland.sink.jsonl
  video:
    plugin: safeland.sink.overlay_video
