# Groups walking together (issue 18 step 4): the tracker's crowded evaluation on the simulator.
# Five groups of two or three people walking side by side 0.8-1.2 m apart (the distance at which
# people who walk together touch in a change mask), three people walking alone and one car, all
# crossing the view of a drone 20 m up (1280x720, fx 1000: 25.6 x 14.4 m on the ground) within 11 s.
# Built only from the simulator's scenario options (plugins/sim_scene/README.md).
#   safeland eval-tracker dut --scenario configs/scenarios/crowd_groups.yaml [--fly-mps 2 --fly-start -11 0]
name: crowd_groups
seed: 31
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 60}
ground:
  texture: grass
  extent_m: [-40, -30, 40, 30]
  m_per_px: 0.02
  patches:
    - {texture: soil, center_m: [-4, 5], size_m: [9, 5], yaw_deg: 15}
  roads:
    - {points_m: [[-40, -0.5], [40, -0.5]], width_m: 6, markings: true}
sun: {azimuth_deg: 135, elevation_deg: 55, shadow_strength: 0.4}
obstacles:
  - {kind: car, center_m: [3, -4.5], yaw_deg: 0}
  - {kind: tree, center_m: [-9, -6], diameter_m: 3, height_m: 6}
objects:
  # pair, 1.0 m apart, walking +x
  - {kind: person, path_m: [[-13, 3.0], [13, 3.0]], speed_mps: 1.4, mode: once}
  - {kind: person, path_m: [[-13, 4.0], [13, 4.0]], speed_mps: 1.4, mode: once}
  # pair, 0.9 m apart, walking -x
  - {kind: person, path_m: [[12, -2.9], [-14, -2.9]], speed_mps: 1.2, mode: once}
  - {kind: person, path_m: [[12, -2.0], [-14, -2.0]], speed_mps: 1.2, mode: once}
  # three abreast, 1.0 m apart, walking +y
  - {kind: person, path_m: [[-7, -9], [-7, 9]], speed_mps: 1.3, mode: once}
  - {kind: person, path_m: [[-6, -9], [-6, 9]], speed_mps: 1.3, mode: once}
  - {kind: person, path_m: [[-5, -9], [-5, 9]], speed_mps: 1.3, mode: once}
  # pair, 0.8 m apart, walking -y
  - {kind: person, path_m: [[6.0, 8.5], [6.0, -9]], speed_mps: 1.5, mode: once}
  - {kind: person, path_m: [[6.8, 8.5], [6.8, -9]], speed_mps: 1.5, mode: once}
  # pair, 1.2 m apart (across the walk), walking diagonally
  - {kind: person, path_m: [[-9.0, 8.2], [5.0, -5.8]], speed_mps: 1.1, mode: once}
  - {kind: person, path_m: [[-8.15, 9.05], [5.85, -4.95]], speed_mps: 1.1, mode: once}
  # alone
  - {kind: person, path_m: [[-13, -5.5], [13, -5.5]], speed_mps: 1.4, mode: once}
  - {kind: person, path_m: [[10, 9], [10, -9]], speed_mps: 1.2, mode: once}
  - {kind: person, path_m: [[-1, 9], [3, -9]], speed_mps: 1.4, mode: once}
  # a car on the road (its lane passes 1 m beside the first pair)
  - {kind: car, path_m: [[-30, 1.2], [30, 1.2]], speed_kmh: 16, mode: once, start_s: 1}
drone:
  start_m: [0, 0, 20]
sensors:
  depth: {invalid_fraction: 0.01}
