# TDH Vision service configuration: one section per component, read in one
# place (app/service/include/tdh/service/service_config.hpp). An unknown key
# at any level, or a section given as a value or a list, stops the service at
# start with the file and the key (exit 2).

# The PLC contract: which register map is served and the handshake timings.
plc_contract:
  register_map: register_map.yaml   # relative to this file
  handshake:
    results_max_age_s: 0.5          # results_valid is cleared when the result is older
    plc_heartbeat_timeout_s: 1.0    # plc_link_ok is cleared when the PLC heartbeat stops changing this long
    vision_heartbeat_period_s: 0.1  # vision_heartbeat increments at this period
    calib_min_samples: 20           # CALIB_START parameter range (0 = configured count)
    calib_max_samples: 100000

# Modbus TCP server (the PLC is the client). 502 needs CAP_NET_BIND_SERVICE (systemd unit).
modbus_tcp:
  enabled: true
  bind: 0.0.0.0
  port: 1502
  # Who may write (FC06, FC16): addresses or CIDR blocks. Others get exception
  # 01 and change nothing (docs/operations.md 2.1). Put the PLC's address here
  # at commissioning; without the key every client may write.
  write_clients: [127.0.0.1]
  # read_clients: [10.20.0.0/24]   # who else may read; absent: every client
  max_clients: 8
  max_clients_per_address: 4   # so that one host cannot take every slot
  idle_timeout_s: 60
  frame_timeout_s: 1.0

# Modbus RTU server on a serial line (the thesis' RS-232 link), the same map.
modbus_rtu:
  enabled: false
  device: /dev/ttyS0
  baud: 19200
  parity: E        # N, E or O
  data_bits: 8
  stop_bits: 1
  unit_id: 1

# ---- The service (tdh-vision run): app/service/include/tdh/service/service_config.hpp ----
# Every key below is optional; the values shown are the defaults.

# The stereo frame source (drivers/camera/include/tdh/drivers/camera/source_config.hpp):
# shm (the simulator's shared-memory ring), replay (a recording), video (V4L2/GStreamer/files)
# or gige (two GigE Vision cameras through Aravis: docs/operations.md section 2.2).
camera:
  source: shm
  reopen_interval_s: 0.5     # a lost source is reopened this often until it works (the one reopen timer)
  shm: {name: /tdh_cameras, lost_after_s: 1.0}

# The detectors. detect.pipe: what a pipe is on this rig and where it can be;
# detect.leds: the in-situ calibration's LED tool.
detect:
  pipe:
    diameter_m: 0.073          # the tubing handled (2 7/8 in)
    width_tolerance: 0.15      # band width window around the model's prediction
    diameter_tolerance: 0.06   # |3-D diameter / diameter_m - 1| accepted (a correct rig: 1-2 %;
                               #   a camera panned 1.5-2 deg since the calibration: 14-19 %)
    max_width_ratio_gap: 0.02  # ...and the two images' widths at most this share apart
    max_width_spread: 0.03     # ...and steady along the axis (median deviation of the width ratios)
    lateral_m: 0.9             # where a pipe can be seen, torso frame {1}: |x1|,
    forward_m: [1.2, 2.3]      #   forward z1
    height_m: [-1.6, 1.4]      #   and height z0
    workspace_x0_m: [-0.55, 0.55]  # where a pipe is presented, base frame {0}: the grab point's box
    workspace_y0_m: [1.4, 2.1]
    max_tilt_deg: 20.0535      # axis from the vertical (0.35 rad)
    min_3d_points: 60
    min_confidence: 0.6        # below: no grab point
    ambiguity_m: 0.05          # two pipes further apart than this: ambiguous, refused
    row_step: 2                # band scan: every row_step-th row
    min_contrast_dn: 12        # background minus band level: the floor, about six times the noise
    threshold_share: 0.7       # local threshold between the deck (0) and the band (1) levels
    max_gap_px: 4              # brighter pixels (a highlight, a rain streak) inside one band
    min_internal_step_dn: 10   # a dark run is split at a step this large (pipe in front of clutter)
    light_pass_drop_share: 0.15  # no pipe found: scan again with thresholds at most this share below the deck (1: off)
  leds:
    threshold_dn: 200          # a pixel above this belongs to an LED
    min_area_px: 3
    max_area_px: 600
    max_aspect: 2.5
    min_fill: 0.35
    max_candidates: 64
    max_dy_px: 6.0             # epipolar band |y_l - y_r| of a left/right pair
    min_disparity_px: 40.0
    max_disparity_px: 400.0

# The active stereo model. Absent: the box is not calibrated, publishes no
# results, and can be calibrated in situ (CALIB_START ... CALIB_ACCEPT).
model:
  path: /var/lib/tdh-vision/model.yaml
  backup_path: /var/lib/tdh-vision/model.yaml.bak   # the previous model, kept on every install

# The robot, for forward kinematics (calibration) and inverse kinematics (set-points).
robot:
  a3_m: 1.0
  theta3_grab_deg: -90.0
  limits: {theta1_deg: [-90.0, 90.0], d2_m: [0.3, 1.4], theta3_deg: [-180.0, 0.0]}

# Constant-velocity Kalman filter on the grab point, predicting to the time
# the PLC acts on the set-point; and the encoder history that gives theta1 at
# each frame's capture time.
filter:
  enabled: true
  # Tuned on the fast-sway scenario (6 cm at 0.6 Hz, about 0.85 m/s^2 at the
  # turns): the pipe's acceleration, and the grab point's noise (about 1-3 mm).
  accel_sigma_mps2: 2.0      # process noise: how fast the swaying pipe may change speed
  meas_sigma_m: 0.003        # grab-point measurement noise
  initial_vel_sigma_mps: 0.5
  gate_chi2: 13.8            # Mahalanobis^2 gate (2 dof, 99.9 %)
  max_consecutive_outliers: 5
  max_gap_s: 0.5             # no accepted measurement for this long: the track is dropped
  max_prediction_s: 0.2
  lead_s: 0.04               # set-points are predicted to publish time + lead_s (PLC poll + scan + drive)
  encoder_history:
    capacity: 256
    max_extrapolation_s: 0.05
    max_gap_s: 0.2
    # How old the encoder values are when the PLC's write of them leaves: the
    # encoders' latency plus the PLC's output delay (a program that writes a
    # scan's outputs at the start of the next scan adds one scan period).
    # The soft PLC: 4 ms encoders + one 10 ms scan. Samples are timed by
    # the PLC's clock (encoder_time) when it writes one, else by its scan
    # line fitted to their arrivals (encoder_clock.hpp).
    latency_s: 0.014

# Online health.
health:
  camera_timeout_s: 0.08     # no frame pair for this long: camera_*_ok and results_valid drop (< 100 ms)
  encoder_max_age_s: 0.25    # newest encoder sample older than this: no results (fault encoder_stale)
  watchdog_period_s: 0.0     # systemd watchdog ping period; 0: half of the unit's WatchdogSec
  processing_budget_s: 0.1   # a frame processed slower than this: PROCESSING_OVERRUN, its result not valid
  on_degraded: stop          # model_degraded: stop (results_valid cleared) or warn (results stay valid, the PLC decides)
  epipolar:                  # |y_l - y_r| of matched detections (thesis 4.2.2)
    window_frames: 150
    min_frames: 30
    degrade_px: 2.0          # windowed median above: model_degraded
    recover_px: 1.2          # below: cleared (hysteresis)
    ewma_alpha: 0.05
  scene:                     # corners of the whole scene matched without the epipolar constraint (a tilt or roll)
    # Off: in 10 min of the default world it flagged once on the monkey board's
    # repeated fingers (3.0 px, 4 checks) and, with so few verdicts there, never
    # recovered. The gripper marker sees tilts in every scene; turn this on for
    # rolls on a textured deck (docs/accuracy/knock.md).
    enabled: false
    period_s: 0.15           # one check on a worker every period_s while tracking pipes (6-10 ms of CPU each)
    window_checks: 8         # checks with a verdict in the median (a textureless scene gives none)
    min_checks: 4
    degrade_px: 2.0          # median |distance to the epipolar line| above: model_degraded
    recover_px: 1.2
  diameter:                  # the pipe's 3-D diameter / detect.pipe.diameter_m: a panned camera changes the depth
    window_frames: 20        # found pipes in the median (0.7 s at 30 Hz)
    min_frames: 10
    degrade: 0.04            # median off by more than 4 %: model_degraded (fault MODEL_DEGRADED)
    recover: 0.025
  taper:                     # the pipe's measured diameter along it, per metre: a camera rolled in its mount
    window_frames: 20        # found pipes in the median (a roll of a deg tapers it by about a / baseline)
    min_frames: 10
    degrade_per_m: 0.010     # median above 1 % per metre: model_degraded (a 0.4 deg roll at 0.53 m)
    recover_per_m: 0.006
  marker:                    # the gripper's LED found against forward kinematics (thesis 2.2.1, 6.2.1)
    enabled: true
    offset_m: [0.0, 0.12, 0.10]   # from the gripper point: along the arm, sideways to its left, up
    search_radius_px: 40     # around each predicted pixel (holds a camera turned by 2.5 deg)
    min_contrast_dn: 40      # the LED's peak over its surroundings (the window's median)
    window_frames: 10        # frames with the marker found in both images
    min_frames: 6
    degrade_px: 3.0          # one camera's median offset above: model_degraded, naming the camera
    recover_px: 2.0

# In-situ calibration over the registers (thesis 3.6.2).
calibration:
  led_heights_m: [0.085, 0.185, 0.285, 0.385]
  holdout_fraction: 0.4      # frames held out for the accuracy test (thesis 6.2.1)
  target_frames: 1500        # 100 % progress
  max_frames: 20000
  min_fit_frames: 60
  max_mae_m: 0.03            # accuracy test: a larger mean error fails the calibration
  samples_dir: /var/lib/tdh-vision/calibration   # raw samples, CSV in the tdh-calib schema
  estimate_k2: false         # k2 held at 0: the sweep covers part of the image only, and a k2 fitted there extrapolates badly at other torso angles
  estimate_arm_sag: true     # arm sag (thesis 6.1.5) estimated with the cameras, linear in d2
  encoder_fit_samples: 3     # a frame's joints: a line through this many encoder samples either side
  max_pending_s: 0.5         # a frame waits this long at most for the samples after it
  reference:                 # surveyed reference points (CALIB_REFERENCE, thesis 6.2.2; docs/operations.md 3.1)
    survey_file: ""          # the survey CSV (tdh-calib's reference schema); empty: CALIB_REFERENCE refused
    bound_m: 0.010           # least survey-to-images disagreement refused (a mistyped coordinate); above it,
                             # only beyond 5 times the point's own triangulation uncertainty
    frames_per_pose: 8       # frames at rest with every LED found, per pose (median pixels)
    pose_tolerance_m: 0.005  # the encoders at a pose against the survey file's joints

logging:
  level: info                # trace, debug, info, warn, error
  repeat_interval_s: 10.0    # a repeated condition is logged at most this often

# The operator's web page (live images with overlays, top view, registers,
# calibration, health trends, event log), its JSON API and /metrics for
# Prometheus. Read-only: commands stay with the PLC. Off the PLC's port.
web:
  enabled: true
  bind: 0.0.0.0
  port: 8080
  token: ""                  # when set, the images need ?token=... or "Authorization: Bearer ..."
  max_clients: 32            # connections at once (a browser holds up to 6); more are refused with 503
  max_header_bytes: 8192     # request line + headers; larger: 431
  header_timeout_s: 5.0      # a request head must arrive within this; else 408
  write_timeout_s: 2.0       # a browser that stops reading is dropped after this
  keep_alive_s: 5.0
  thread_nice: 10            # the web threads run this much nicer than the loop, which gets the CPU first
  thread_idle: false         # true: also in the idle scheduling class (the loop takes a core from them at
                             # once; on a box other work keeps busy the page then starves)
  frame_rate_hz: 10          # frames handed to the page at most this often (only while one watches)
  jpeg_quality: 80
  pipe_diameter_m: 0.073     # draws the band edges on both sides of the fitted axis
  trend_period_s: 5.0        # one health trend point per period, an hour kept
  # Frame pairs worth a look later, as PNG pairs with the result, the joints
  # and the model (tdh-vision locate reproduces them), in a ring on disk:
  # failed or low-confidence detections, calibration frames with LEDs
  # rejected, the frames around every fault. Listed on the page.
  image_log:
    enabled: true
    dir: /var/lib/tdh-vision/images
    quota_mb: 500            # the oldest entries are deleted beyond this
    low_confidence: 0.8      # a found pipe below this confidence is kept
    min_interval_s: 2.0      # per reason: a condition that lasts is kept this often at most
    fault_frames_after: 2    # frames kept after a fault begins (and the one before it, and the one at it)
