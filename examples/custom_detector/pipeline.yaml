# The example detector (built out of tree) beside the built-in canny_plz, on the simulator's
# built-in scene (a field seen from 20 m), at a quarter of the default resolution (320x180).
#   safeland run examples/custom_detector/pipeline.yaml --max-frames 10 --out out/example
schema_version: 1
description: "texture_zones (out-of-tree example plugin) beside canny_plz"
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {render_scale: 0.25, seed: 1}
  canny:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  texture:
    plugin: safeland.detector.texture_zones
    inputs: {frame: camera.frame}
  log:
    plugin: safeland.sink.jsonl
