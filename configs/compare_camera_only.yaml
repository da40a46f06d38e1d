# Camera only (no depth sensor, the paper's setup): the image-only method against motion depth and the
# terrain filter, on the same simulated frames, scored against the simulator's exact free mask.
# The drone flies a straight survey line at 20 m and 3 m/s (5 frames/s, so a keyframe pair reaches
# the motion-depth filter's 6 % baseline every 2 frames); no decision stage, so the flight is the same
# whatever the detectors find.
#
#   safeland compare configs/compare_camera_only.yaml --out out/compare_camera_only \
#     --scenario configs/scenarios/rural.yaml --scenario configs/scenarios/urban.yaml --scenario configs/scenarios/suburban.yaml
#
# "clean zones" is the share of zones whose disc is at least 99 % free (docs/compare.md); the issue's
# "zones entering an obstacle" are the others.
schema_version: 1
stages:
  camera:
    plugin: safeland.source.sim_scene
    params:
      scenario: scenarios/rural.yaml
      seed: 1
      depth: 0
      fps: 5
      render_scale: 0.5
      max_duration_s: 20
      control: script
      start_height_m: 20
      set: "drone.start_m.0=-25;drone.start_m.1=18;drone.script=[{until_s: 1, mode: hover}, {mode: velocity, velocity_mps: [2.27, -1.97, 0]}]"
  image_only:            # the paper's method alone: canny_plz with no depth to check against
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  image_terrain:         # configs/paper.yaml without a depth camera: the terrain filter after it
    plugin: safeland.filter.terrain
    inputs: {frame: camera.frame, zones: image_only.zones}
  parallax:              # height from the drone's own motion (NaN where unknown)
    plugin: safeland.filter.motion_depth
    params: {mode: replace, min_gradient: 2}   # weak texture measured too (plugins/motion_depth/README.md)
    inputs: {frame: camera.frame}
  motion:                # canny_plz's depth check on the motion-depth frame
    plugin: safeland.detector.canny_plz
    inputs: {frame: parallax.frame}
  motion_terrain:        # configs/camera_only.yaml: motion depth and the terrain filter
    plugin: safeland.filter.terrain
    inputs: {frame: parallax.frame, zones: motion.zones}
