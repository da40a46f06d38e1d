# Suburban scene (the paper's third setting): detached houses with gardens, hedges and trees,
# driveways, a residential street with parked cars. Free patches are small. Format:
# plugins/sim_scene/README.md.
name: suburban
seed: 13
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 120}
ground:
  texture: grass
  extent_m: [-70, -50, 70, 50]
  m_per_px: 0.025
  patches:
    - {texture: concrete, center_m: [-18, -4], size_m: [3, 8]}
    - {texture: concrete, center_m: [6, -4], size_m: [3, 8]}
    - {texture: concrete, center_m: [30, -4], size_m: [3, 8]}
    - {texture: soil, center_m: [-6, 12], size_m: [6, 3]}
  roads:
    - {points_m: [[-70, -12], [70, -12]], width_m: 7, markings: true}
sun: {azimuth_deg: 160, elevation_deg: 50}
obstacles:
  - {kind: building, center_m: [-24, 6], size_m: [11, 9], height_m: 7, color_bgr: [70, 80, 150]}
  - {kind: building, center_m: [0, 6], size_m: [10, 9], height_m: 6.5, color_bgr: [90, 90, 110]}
  - {kind: building, center_m: [24, 6], size_m: [12, 9], height_m: 7.5, color_bgr: [60, 70, 130]}
  - {kind: box, center_m: [-12, 10], size_m: [0.6, 14], height_m: 1.5, color_bgr: [40, 90, 50]}
  - {kind: box, center_m: [12, 10], size_m: [0.6, 14], height_m: 1.5, color_bgr: [40, 90, 50]}
  - {kind: tree, center_m: [-8, 15], diameter_m: 4, height_m: 7}
  - {kind: tree, center_m: [15, 16], diameter_m: 5, height_m: 8}
  - {kind: tree, center_m: [-30, -5], diameter_m: 3, height_m: 5}
  - {kind: tree, center_m: [36, -4], diameter_m: 3.5, height_m: 6}
  - {kind: car, center_m: [-18, -3], yaw_deg: 90}
  - {kind: car, center_m: [6, -2.5], yaw_deg: 90}
  - {kind: car, center_m: [-4, -9.5], yaw_deg: 0}
  - {kind: car, center_m: [18, -9.5], yaw_deg: 0}
  - {kind: pole, center_m: [-10, -8], diameter_m: 0.3, height_m: 7}
objects:
  - {id: 1, kind: person, path_m: [[-40, -7.5], [40, -7.5]], speed_kmh: 5, mode: pingpong}
  - {id: 2, kind: cyclist, path_m: [[60, -13], [-60, -13]], speed_kmh: 10.2, mode: loop}
  - {id: 3, kind: person, path_m: [[-8, 1], [-3, 1], [-3, -1]], speed_kmh: 3, start_s: 5, mode: pingpong}
drone:
  start_m: [0, 0, 25]
sensors:
  depth: {invalid_fraction: 0.01}
