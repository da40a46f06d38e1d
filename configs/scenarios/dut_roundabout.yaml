# Crowded composite scene (issue 18 step 4): the DUT campus roundabout_01 clip, which no tracker
# parameter was tuned on - its GSOC background (real nadir photo, 26.35 px/m, moving people removed)
# with every pedestrian and vehicle of the clip moved along its real filtered trajectory. About 33
# pedestrians per frame, many walking in groups (people within 1.5 m of another are most of them).
# The data is referenced, never copied (${data_dir}: the `data_dir` param, else $SAFELAND_DATA_DIR,
# else ../shared/data). Ground frame = DUT metres (x = u / 26.35, y = v / 26.35); the background
# covers about 30 x 26.5 m. The clip is 167 frames at 23.98 fps (7 s; trajectories repeat every 7 s).
# Unlike dut_composite.yaml no static obstacles were measured on this background: the depth image
# is flat ground under its parked cars and trees (the tracker only reads depth inside moving blobs).
#   safeland eval-tracker dut --scenario configs/scenarios/dut_roundabout.yaml --seconds 7 [--fly-mps 2 --fly-start 10.7 13.5]
name: dut_roundabout
seed: 22
camera: {width_px: 1280, height_px: 720, fx_px: 1000, fps: 30}
run: {max_duration_s: 120}
ground:
  texture: asphalt
  extent_m: [-12, -12, 42, 38]
  m_per_px: 0.0357
  orthophoto:
    path: ${data_dir}/dut_campus_topview/roundabout_01/roundabout_01_background_GSOC.png
    pixels_per_m_file: ${data_dir}/dut_campus_topview/roundabout_01/roundabout_01_ratio_pixel2meter.txt
    origin_m: [0, 0]
sun: {azimuth_deg: 135, elevation_deg: 60, shadow_strength: 0.35}
trajectory_sets:
  - file: ${data_dir}/dut_campus_topview/roundabout_01/roundabout_01_traj_ped_filtered.csv
    kind: person
    fps: 23.98
    loop_s: 7.0
  - file: ${data_dir}/dut_campus_topview/roundabout_01/roundabout_01_traj_veh_filtered.csv
    kind: car
    fps: 23.98
    loop_s: 7.0
drone:
  start_m: [17.7, 13.5, 20]
sensors:
  depth: {invalid_fraction: 0.01}
