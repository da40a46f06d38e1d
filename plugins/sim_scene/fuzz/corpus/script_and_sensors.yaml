#set drone.control=script;sensors.rangefinder.max_range_m=30
drone:
  start_m: [1, 2, 10]
  control: script
  script:
    - {until_s: 2, velocity_mps: [1, 0, 0]}
    - {until_s: 4, position_m: [0, 0, 5]}
sensors:
  rangefinder: {noise_m: 0.02, dropout_probability: 0.1, max_range_m: 60}
  image: {noise_sigma: 1, motion_blur: true, exposure_s: 0.02}
sun: {azimuth_deg: 10, elevation_deg: 20, shadow_strength: 0.9}
