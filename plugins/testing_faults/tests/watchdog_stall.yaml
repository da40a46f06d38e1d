# The stage watchdog by hand (docs/reliability.md, catalogue entry 55): the test detector stalls
# 3 s on frame 40 against its 100 ms deadline. Run from the build folder's parent:
#   build/bin/safeland run plugins/testing_faults/tests/watchdog_stall.yaml --plugin-path build/lib/safeland/testing_plugins \
#     --out /tmp/stall --set zones.fault=stall --set zones.fault_from=40 --set zones.fault_frames=3 --set zones.stall_ms=3000
schema_version: 1
stages:
  camera: {plugin: safeland.testing.source, inputs: {feedback: mission.decision}}
  zones: {plugin: safeland.testing.detector, deadline_ms: 100, inputs: {frame: camera.frame}}
  tracks: {plugin: safeland.testing.tracker, inputs: {frame: camera.frame}}
  below: {plugin: safeland.testing.occupancy, inputs: {frame: camera.frame, zones: zones.zones}}
  mission:
    plugin: safeland.decision.eta_gap
    inputs: {frame: camera.frame, zones: zones.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log: {plugin: safeland.sink.jsonl}
