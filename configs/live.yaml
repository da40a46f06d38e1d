# A live flight: a downward camera on the companion computer and the autopilot over MAVLink
# (docs/flying-a-drone.md). The camera-only method of configs/camera_only.yaml (motion depth, the
# terrain filter, the motion tracker, the quadrant grid and the paper's ETA-gap rule) on frames of
# safeland.source.live, whose vehicle state and height come from the autopilot's telemetry; the
# decision goes back as LANDING_TARGET and, with guided: true, as offboard/guided setpoints.
#
#   safeland validate configs/live.yaml
#   safeland run configs/live.yaml --out out/live        # Ctrl-C ends it; the setpoints stop
#
# Change to your hardware: camera (and fx_px, calibration_width_px from your calibration),
# camera_yaw_deg (both stages), the endpoint (both stages: one shared link), landing_target
# (PX4: both; ArduPilot: angles). PX4 SITL sends to udp 14540 on the companion; a serial link is
# serial:/dev/ttyAMA0:921600 (or /dev/ttyACM0) in both stages.
schema_version: 1
stages:
  camera:
    plugin: safeland.source.live
    params:
      camera: "v4l2src device=/dev/video0 ! video/x-raw,width=1280,height=720,framerate=30/1 ! videoconvert ! video/x-raw,format=BGR ! appsink drop=true max-buffers=1"
      fx_px: 1000                 # focal length at 1280 px wide, from your calibration
      calibration_width_px: 1280
      camera_latency_s: 0.05      # measured exposure-to-arrival delay of the camera
      camera_yaw_deg: 90          # image top towards the nose
      endpoint: "udpin:0.0.0.0:14540"
      telemetry_max_age_s: 0.5
      height_source: auto         # DISTANCE_SENSOR, else ALTITUDE; never NED z
      timesync_hz: 10             # TIMESYNC with the autopilot: its sample times on our clock
  parallax:
    plugin: safeland.filter.motion_depth
    params: {mode: replace, min_gradient: 2}   # weak texture measured too (plugins/motion_depth/README.md)
    inputs: {frame: camera.frame}
  zones:
    plugin: safeland.detector.canny_plz
    inputs: {frame: parallax.frame}
  terrain:
    plugin: safeland.filter.terrain
    inputs: {frame: parallax.frame, zones: zones.zones}
  tracks:
    plugin: safeland.tracker.motion
    inputs: {frame: camera.frame}
  below:
    plugin: safeland.occupancy.quadrant_grid
    inputs: {frame: parallax.frame, zones: terrain.zones}
  mission:
    plugin: safeland.decision.eta_gap
    params: {clearance_s: 20}
    inputs: {frame: camera.frame, zones: terrain.zones, tracks: tracks.tracks, occupancy: below.occupancy}
  log:
    plugin: safeland.sink.jsonl
  autopilot:
    plugin: safeland.sink.mavlink
    params:
      endpoint: "udpin:0.0.0.0:14540"   # the same link as the camera's telemetry
      guided: true                      # stream setpoints (PX4 offboard / ArduPilot guided)
      landing_target: both              # PX4; ArduPilot: angles
      camera_yaw_deg: 90
      setpoint_hz: 20
      decision_timeout_s: 0.5
