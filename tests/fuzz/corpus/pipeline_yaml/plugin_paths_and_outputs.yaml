schema_version: 1
plugin_paths: [plugins, ../elsewhere, /tmp]
stages:
  camera:
    plugin: safeland.source.sim_scene
    outputs: {frame: cam.frame}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: cam.frame}
    outputs: {zones: cam.frame}
  log:
    plugin: safeland.sink.jsonl
    inputs: {frame: cam.frame}
