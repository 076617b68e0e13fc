# The reference scenario: the thesis' rig and workspace (DESIGN.md section 5).
# Units are in the key names. Sections: world (read by the world model),
# calibration and validation (the in-situ sweep and the thesis' accuracy areas),
# and the sections of the soft PLC (pipes, plc, ...), read by sim_plc.
name: default
seed: 1

world:
  rig:
    image: {width: 640, height: 480}
    baseline_m: 0.53        # thesis 2.2.1: 21 in
    height_m: 1.90          # camera centres above the gripper plane (thesis 2.2.2)
    forward_m: 0.0
    tilt_deg: 44.0          # parallel optical axes tilted down to see y0 = 1.5-2.0 m
    left:
      focal_px: 875.0
      principal_px: [319.5, 239.5]
      k1: 0.018             # about 1.5 px of radial distortion at the corners
      k2: 0.0
      misalign_deg: [0.0, 0.0, 0.0]
    right:
      focal_px: 875.0
      principal_px: [322.0, 241.0]
      k1: 0.020
      k2: 0.0
      misalign_deg: [0.15, 0.05, 0.3]   # tilt, pan, roll: y_l and y_r differ slightly
  robot:
    a3_m: 1.0
    theta3_grab_deg: -90.0
    limits: {theta1_deg: [-90.0, 90.0], d2_m: [0.3, 1.4], theta3_deg: [-180.0, 0.0]}
    max_velocity: [0.6, 0.5, 1.0]        # rad/s, m/s, rad/s
    max_acceleration: [1.5, 1.0, 3.0]    # rad/s^2, m/s^2, rad/s^2
    sag_max_drop_m: 0.01                 # thesis 6.1.5: the arm sags when retracted
  tool:
    led_heights_m: [0.085, 0.185, 0.285, 0.385]
  noise:
    pixel_sigma_px: 0.15
    encoder_theta_resolution_rad: 9.587e-05   # 16-bit absolute encoder
    encoder_d2_resolution_m: 0.0001
    timing_jitter_s: 0.002
    outlier_fraction: 0.0
    outlier_min_px: 5.0
    outlier_max_px: 25.0
    arm_sag: true

calibration:
  theta1_deg: 0.0
  d2_m: [0.55, 1.15]              # 60 cm radial
  theta3_deg: [-112.5, -67.5]     # 45 deg sector
  samples: 4500
  holdout_samples: 3000

validation:
  led_height_m: 0.085
  theta1_deg: [-27.8, 5.6]
  samples_per_area: 3000
  areas:
    - {name: R1, x_m: [-0.35, 0.35], y_m: [1.5, 2.0]}
    - {name: R2, x_m: [-0.40, 0.40], y_m: [1.5, 2.0]}
    - {name: R3, x_m: [-0.45, 0.45], y_m: [1.5, 2.0]}
