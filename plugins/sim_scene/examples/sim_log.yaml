# The simulator alone, logged: every frame's vehicle state and the ground truth go to the JSON log.
#   safeland run plugins/sim_scene/examples/sim_log.yaml --max-frames 90 --set camera.scenario=../../../configs/scenarios/urban.yaml
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: ../../../configs/scenarios/dynamic.yaml, seed: 1}
  log:
    plugin: safeland.sink.jsonl
