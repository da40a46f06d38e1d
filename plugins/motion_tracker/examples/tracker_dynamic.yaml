# The tracker on the simulator's dynamic scene (people, a cyclist and a car at the paper's
# 5 / 10.2 / 16 km/h), logged: every frame's tracks and the ground truth go to the JSON log.
#   safeland run plugins/motion_tracker/examples/tracker_dynamic.yaml --max-frames 300
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: ../../../configs/scenarios/dynamic.yaml, seed: 1, control: script}
  tracker:
    plugin: safeland.tracker.motion
    params: {work_width_px: 640, confirm_hits: 5, max_misses: 10}
    inputs: {frame: camera.frame}
  log:
    plugin: safeland.sink.jsonl
