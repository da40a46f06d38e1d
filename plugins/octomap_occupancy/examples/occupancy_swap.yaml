# Occupancy stages over the simulator's default dynamic scene, logged to JSON lines. Swap the stage
# by changing the `plugin:` line of `below` only (quadrant_grid <-> octomap); nothing else changes.
#
#   safeland run plugins/octomap_occupancy/examples/occupancy_swap.yaml --max-frames 90 --out /tmp/occ \
#       --set below.save_path=/tmp/occ/map.bt
#   octovis /tmp/occ/map.bt        # or: convert_octree /tmp/occ/map.bt /tmp/occ/map.ot
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params: {scenario: ../../../configs/scenarios/dynamic.yaml, seed: 1, render_scale: 0.5}
  below:
    plugin: safeland.occupancy.octomap        # or safeland.occupancy.quadrant_grid
    inputs: {frame: camera.frame}
  log:
    plugin: safeland.sink.jsonl
