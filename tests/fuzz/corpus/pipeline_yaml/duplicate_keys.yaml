schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    plugin: safeland.source.replay
    params: {seed: 1, seed: 2}
  mission:
    plugin: safeland.decision.eta_gap
    params: {clearance_s: 20, clearance_s: 0}
    inputs: {frame: camera.frame, zones: camera.frame}
