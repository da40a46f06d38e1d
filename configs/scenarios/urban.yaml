# Urban scene (the paper's second setting): a block of tall buildings along streets with parked
# cars, lamp poles and a small concrete plaza with a lawn, the only open ground. Format:
# plugins/sim_scene/README.md.
name: urban
seed: 12
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 120}
ground:
  texture: concrete
  extent_m: [-70, -50, 70, 50]
  m_per_px: 0.025
  patches:
    - {texture: grass, center_m: [2, 1], size_m: [9, 7]}
    - {texture: concrete, center_m: [2, 1], diameter_m: 2}
  roads:
    - {points_m: [[-70, -11], [70, -11]], width_m: 8, markings: true}
    - {points_m: [[-70, 13], [70, 13]], width_m: 8, markings: true}
    - {points_m: [[-14, -50], [-14, 50]], width_m: 8, markings: true}
    - {points_m: [[18, -50], [18, 50]], width_m: 8, markings: true}
sun: {azimuth_deg: 200, elevation_deg: 60}
obstacles:
  - {kind: building, center_m: [-32, 0], size_m: [22, 14], height_m: 24}
  - {kind: building, center_m: [36, 0], size_m: [20, 14], height_m: 18}
  - {kind: building, center_m: [2, 28], size_m: [24, 16], height_m: 15}
  - {kind: building, center_m: [2, -28], size_m: [24, 16], height_m: 21}
  - {kind: building, center_m: [-32, 30], size_m: [20, 18], height_m: 12}
  - {kind: building, center_m: [36, -29], size_m: [20, 18], height_m: 27}
  - {kind: building, center_m: [9, 4], size_m: [4, 6], height_m: 4}
  - {kind: tree, center_m: [-4, 5], diameter_m: 3, height_m: 6}
  - {kind: car, center_m: [-5, -8.2], yaw_deg: 0}
  - {kind: car, center_m: [1, -8.2], yaw_deg: 0}
  - {kind: car, center_m: [11, -8.2], yaw_deg: 0}
  - {kind: car, center_m: [-2, 10.2], yaw_deg: 180}
  - {kind: car, center_m: [21, 4], yaw_deg: 90}
  - {kind: pole, center_m: [-8, -6.5], diameter_m: 0.3, height_m: 8}
  - {kind: pole, center_m: [8, -6.5], diameter_m: 0.3, height_m: 8}
  - {kind: pole, center_m: [0, 8.5], diameter_m: 0.3, height_m: 8}
objects:
  - {id: 1, kind: car, path_m: [[-70, -13], [70, -13]], speed_kmh: 16, mode: loop}
  - {id: 2, kind: person, path_m: [[-9, -6], [12, -6], [12, 8], [-9, 8]], speed_kmh: 5, mode: loop}
  - {id: 3, kind: cyclist, path_m: [[16, -50], [16, 50]], speed_kmh: 10.2, mode: pingpong}
drone:
  start_m: [0, 0, 35]
sensors:
  depth: {invalid_fraction: 0.01}
