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
  # One LED on the gripper, lit whenever the tool's LEDs are not, drawn where
  # the gripper really is (arm error included); the box checks it against
  # forward kinematics (health.marker). offset_m: along the gripper arm,
  # sideways to its left, up from the gripper point. Absent: on, as here.
  gripper_marker: {enabled: true, offset_m: [0.0, 0.12, 0.10]}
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
  reference_poses: 8              # surveyed reference points (thesis 6.2.2), 4 LEDs each
  survey_sigma_m: 0.0005          # a total station at 2-3 m: 0.5 mm per coordinate

validation:
  led_height_m: 0.085
  theta1_deg: [-27.8, 5.6]
  samples_per_area: 3000
  areas:
    - {name: R1, x_m: [-0.35, 0.35], y_m: [1.5, 2.0]}
    - {name: R2, x_m: [-0.40, 0.40], y_m: [1.5, 2.0]}
    - {name: R3, x_m: [-0.45, 0.45], y_m: [1.5, 2.0]}

# ---- soft PLC sections (sim_plc: load_pipes, load_plc_spec) ----
# The stand being tripped out: hangs near-vertically from the elevator,
# crosses the gripper plane z0 = 0 in the workspace, sways and is lifted.
pipes:
  present: true
  diameter_m: 0.073          # 2 7/8 in tubing
  albedo: 0.12               # dark steel
  length_m: 9.0
  below_plane_m: 3.0         # reach below the gripper plane when presented
  pivot_height_m: 6.0        # elevator hang point above the plane
  x_m: [-0.30, 0.30]         # each new pipe's rest crossing point, uniform (seeded)
  y_m: [1.60, 1.90]
  max_tilt_deg: 1.0
  sway_amplitude_m: 0.02     # at the gripper plane
  sway_frequency_hz: 0.25
  lift_speed_m_s: 0.25       # the elevator pulls the stand at this speed...
  lift_travel_m: 1.0         # ...this far, then stops
  racked_clear_m: 0.5        # lifted clear while held, before racking

# Stands racked in the fingers (clutter): as dark as the target, wider, lighter.
clutter:
  - {x_m: -0.62, y_m: 2.10, diameter_m: 0.073, albedo: 0.12}
  - {x_m: -0.71, y_m: 2.12, diameter_m: 0.073, albedo: 0.12}
  - {x_m: 0.64, y_m: 2.15, diameter_m: 0.114, albedo: 0.18}
  - {x_m: 0.74, y_m: 2.18, diameter_m: 0.089, albedo: 0.35}
  - {x_m: -0.58, y_m: 1.35, diameter_m: 0.060, albedo: 0.55}

plc:
  scan_period_s: 0.010
  link:
    stale_scans: 10            # result counter unchanged 10 scans (3 frames at 30 Hz) -> controlled stop
    heartbeat_timeout_s: 0.35  # the vision heartbeat changes at 10 Hz
    connect_timeout_s: 1.0
    response_timeout_s: 0.05
    link_lost_abort_s: 3.0     # a program that needs vision fails (exit 1) after this long without the box
  encoders:
    latency_s: 0.004
    noise_counts: 0.3
  tripout:
    ready: {theta1_deg: 0.0, d2_m: 0.45, theta3_deg: -90.0}
    align_tolerance_deg: 3.0
    approach_tolerance_m: 0.008
    settle_scans: 5
    grab_tolerance_m: 0.02
    gripper_close_s: 0.25
    gripper_open_s: 0.25
    lift_s: 1.0
    max_attempts: 3
    present_delay_s: 0.5
    rack_slots:
      - {x_m: -0.90, y_m: 1.90}
      - {x_m: -0.98, y_m: 1.90}
      - {x_m: -1.06, y_m: 1.90}
      - {x_m: -0.90, y_m: 2.00}
      - {x_m: -0.98, y_m: 2.00}
      - {x_m: -1.06, y_m: 2.00}
  calibration:
    rows: 7
    row_speed_fraction: 0.5
    mount_s: 0.5
    ack_timeout_s: 2.0
    result_timeout_s: 120.0
    accept_max_rms_mm: 3.0
    accept_max_error_mm: 20.0   # the gripper's grab tolerance: one odd held-out frame must not fail a good model
  jog_speed_fraction: 0.3

camera_feed:
  frame_rate_hz: 30.0        # thesis 2.5: 30 ms frames
