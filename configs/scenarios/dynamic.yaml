# Dynamic scene (the default of configs/paper.yaml): an open grass field with people, a cyclist and
# a car crossing the candidate landing zones at the speeds of the paper's Table II (5, 10.2 and
# 16 km/h). The drone starts at 25 m and must find a zone, approach, wait for the traffic, descend
# and land. Format: plugins/sim_scene/README.md.
name: dynamic
seed: 1
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 240, stop_after_landed_s: 1.0}
ground:
  texture: grass
  extent_m: [-70, -60, 70, 60]
  m_per_px: 0.025
  patches:
    - {texture: soil, center_m: [-18, -14], size_m: [14, 9], yaw_deg: 12}
    - {texture: gravel, center_m: [24, 12], size_m: [10, 6], yaw_deg: -8}
  roads:
    - {points_m: [[-70, 22], [70, 22]], width_m: 7, markings: true}
    - {points_m: [[30, 22], [30, -60]], width_m: 6, markings: true}
sun: {azimuth_deg: 140, elevation_deg: 55, shadow_strength: 0.45}
obstacles:
  - {kind: building, center_m: [-24, 34], size_m: [16, 10], height_m: 9}
  - {kind: building, center_m: [42, -8], size_m: [10, 12], yaw_deg: 0, height_m: 7}
  - {kind: tree, center_m: [-8, -9], diameter_m: 5.5, height_m: 8}
  - {kind: tree, center_m: [14, -12], diameter_m: 4.5, height_m: 6.5}
  - {kind: tree, center_m: [-30, 6], diameter_m: 6, height_m: 9}
  - {kind: tree, center_m: [20, 4], diameter_m: 3.5, height_m: 5}
  - {kind: car, center_m: [8, 17.5], yaw_deg: 0}
  - {kind: car, center_m: [-4, 17.5], yaw_deg: 0}
  - {kind: pole, center_m: [2, 18.5], diameter_m: 0.3, height_m: 8}
  - {kind: pole, center_m: [-20, 18.5], diameter_m: 0.3, height_m: 8}
objects:
  # Timed so that each crosses the open field around the start (0, 0) between 10 and 22 s, while
  # the mission is choosing and approaching a zone, then walks/drives on and comes back (pingpong).
  # 5 km/h: people walking across the open field.
  - {id: 1, kind: person, path_m: [[-14, 2], [35, 6]], speed_kmh: 5, start_s: 0, mode: pingpong}
  - {id: 2, kind: person, path_m: [[4, -18], [-2, 40]], speed_kmh: 5, start_s: 4, mode: pingpong}
  - {id: 3, kind: person, path_m: [[-30, -4], [30, -2]], speed_kmh: 5, start_s: 0, mode: pingpong}
  # 10.2 km/h: a cyclist on a diagonal.
  - {id: 4, kind: cyclist, path_m: [[-25, -18.5], [40, 25]], speed_kmh: 10.2, start_s: 2, mode: pingpong}
  # 16 km/h: a car crossing the field on a track 10 m east of the start, and one on the road.
  - {id: 5, kind: car, path_m: [[10, -40], [10, 55]], speed_kmh: 16, start_s: 2, mode: pingpong}
  - {id: 6, kind: car, path_m: [[-70, 24], [70, 24]], speed_kmh: 16, start_s: 0, mode: loop}
drone:
  start_m: [0, 0, 25]
  max_horizontal_speed_mps: 5
  max_vertical_speed_mps: 2
  max_accel_mps2: 3
  radius_m: 0.5
sensors:
  depth: {enabled: true, noise_k: 0.001, invalid_fraction: 0.01, max_range_m: 40}
  rangefinder: {noise_m: 0.02, dropout_probability: 0.0, max_range_m: 60}
  image: {noise_sigma: 2.0, motion_blur: false, exposure_s: 0.01}
