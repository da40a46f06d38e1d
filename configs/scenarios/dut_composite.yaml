# Composite scene: a real nadir background (DUT campus, intersection_01, GSOC background with the
# moving people removed and the parked cars kept, 28.008 px/m) with people and cars moved along the
# real DUT trajectories (positions and velocities from *_filtered.csv). The data is referenced,
# never copied: ${data_dir} is the `data_dir` param, else $SAFELAND_DATA_DIR, else ../shared/data.
#
# Ground frame = DUT metres: x = u / 28.008, y = v / 28.008 of the background image (as the DUT
# files). The background covers about 27 x 24 m. The static obstacles below (parked cars, trees,
# a hedge, a lamp post) were measured by hand on the background image (about +-0.2 m) so that the
# free mask and the depth image do not treat them as free ground; `draw: false` because the photo
# already shows them. The clip is 11 s long; the trajectory sets repeat every 11 s (loop_s).
name: dut_composite
seed: 21
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 120}
ground:
  texture: asphalt
  extent_m: [-12, -12, 40, 36]
  m_per_px: 0.0357
  orthophoto:
    path: ${data_dir}/dut_campus_topview/intersection_01/intersection_01_background_GSOC.png
    pixels_per_m_file: ${data_dir}/dut_campus_topview/intersection_01/intersection_01_ratio_pixel2meter.txt
    origin_m: [0, 0]
sun: {azimuth_deg: 135, elevation_deg: 60, shadow_strength: 0.35}
obstacles:
  - {kind: car, center_m: [19.85, 5.75], size_m: [4.6, 1.86], height_m: 1.5, draw: false}
  - {kind: car, center_m: [19.57, 8.68], size_m: [4.3, 1.8], height_m: 1.5, draw: false}
  - {kind: tree, center_m: [15.7, 0.6], diameter_m: 6.0, height_m: 8, draw: false}
  - {kind: tree, center_m: [3.0, 21.8], diameter_m: 6.5, height_m: 8, draw: false}
  - {kind: box, center_m: [25.9, 9.7], size_m: [2.3, 2.6], height_m: 1.2, draw: false}
  - {kind: pole, center_m: [6.43, 20.6], diameter_m: 0.3, height_m: 6, draw: false}
trajectory_sets:
  - file: ${data_dir}/dut_campus_topview/intersection_01/intersection_01_traj_ped_filtered.csv
    kind: person
    fps: 23.98
    loop_s: 11.0
  - file: ${data_dir}/dut_campus_topview/intersection_01/intersection_01_traj_veh_filtered.csv
    kind: car
    fps: 23.98
    loop_s: 11.0
drone:
  start_m: [13.5, 12.0, 20]
sensors:
  depth: {invalid_fraction: 0.01}
