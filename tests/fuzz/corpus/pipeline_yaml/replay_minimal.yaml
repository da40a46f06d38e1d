schema_version: 1
description: a replay folder through the paper's detector into the log
stages:
  camera:
    plugin: safeland.source.replay
    params: {input: frames, telemetry_csv: telemetry.csv, fx_px: 1000, altitude_m: -1, max_frames: 10}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  log:
    plugin: safeland.sink.jsonl
    params: {frames_file: frames.jsonl}
