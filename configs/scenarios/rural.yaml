# Rural scene (the paper's first setting): fields of grass and bare soil, a dirt track, a farm
# building, scattered trees. Large free areas. Static: the drone hovers at 30 m unless a decision
# stage drives it. Format: plugins/sim_scene/README.md.
name: rural
seed: 11
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 120}
ground:
  texture: grass
  extent_m: [-80, -60, 80, 60]
  m_per_px: 0.03
  patches:
    - {texture: soil, center_m: [-30, -15], size_m: [40, 22], yaw_deg: 5}
    - {texture: soil, center_m: [35, 18], size_m: [30, 20], yaw_deg: -3}
    - {texture: gravel, center_m: [22, -20], size_m: [12, 8]}
  roads:
    - {points_m: [[-80, 4], [-10, 2], [20, -6], [80, -10]], width_m: 4, markings: false}
sun: {azimuth_deg: 120, elevation_deg: 45}
obstacles:
  - {kind: building, center_m: [24, -20], size_m: [12, 8], yaw_deg: 10, height_m: 6, color_bgr: [80, 85, 140]}
  - {kind: building, center_m: [12, -22], size_m: [6, 5], yaw_deg: 10, height_m: 3.5}
  - {kind: tree, center_m: [-6, 12], diameter_m: 7, height_m: 10}
  - {kind: tree, center_m: [-14, 14], diameter_m: 5, height_m: 8}
  - {kind: tree, center_m: [5, -8], diameter_m: 4, height_m: 6}
  - {kind: tree, center_m: [28, 6], diameter_m: 6, height_m: 9}
  - {kind: tree, center_m: [-40, 9], diameter_m: 5, height_m: 7}
  - {kind: pole, center_m: [-10, 5], diameter_m: 0.25, height_m: 9}
  - {kind: car, center_m: [18, -12], yaw_deg: 80}
objects:
  - {id: 1, kind: person, path_m: [[-20, -6], [-2, -4]], speed_kmh: 4, start_s: 0, mode: pingpong}
drone:
  start_m: [0, 0, 30]
sensors:
  depth: {invalid_fraction: 0.01}
