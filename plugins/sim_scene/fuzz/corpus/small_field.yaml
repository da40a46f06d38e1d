name: small_field
seed: 3
camera: {width_px: 160, height_px: 120, fx_px: 150, fps: 10}
ground:
  texture: grass
  extent_m: [-20, -15, 20, 15]
  m_per_px: 0.05
  patches:
    - {texture: soil, center_m: [-5, -4], size_m: [6, 4], yaw_deg: 12}
    - {color_bgr: [40, 90, 200], center_m: [6, 5], diameter_m: 3}
  roads:
    - {points_m: [[-20, 8], [20, 8], [25, 30]], width_m: 6, markings: true}
obstacles:
  - {kind: building, center_m: [-12, 10], size_m: [6, 5], height_m: 6}
  - {kind: tree, center_m: [8, -6], diameter_m: 4, height_m: 7}
objects:
  - {id: 1, kind: person, path_m: [[-10, 0], [10, 2]], speed_kmh: 5, start_s: 0, mode: pingpong}
drone: {start_m: [0, 0, 15], start_yaw_deg: 30}
sensors: {depth: {enabled: true, noise_k: 0.001}}
