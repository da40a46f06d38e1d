schema_version: 1
stages:
  camera: &src
    plugin: safeland.source.sim_scene
    params: &p {scenario: random, seed: 7, width_px: 320, height_px: 240}
    inputs: {feedback: mission.decision}
  other:
    <<: *src
    params: *p
  zones: {plugin: safeland.detector.canny_plz, inputs: {frame: camera.frame}}
  mission:
    plugin: safeland.decision.reactive
    inputs: {frame: camera.frame, zones: zones.zones}
  log: {plugin: safeland.sink.jsonl}
