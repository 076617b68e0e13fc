# TDH Vision service configuration: one section per component.
# Camera, model and filter sections are added by their components.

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
# shm (the simulator's shared-memory ring), replay (a recording) or video (V4L2/GStreamer/files).
camera:
  source: shm
  reopen_interval_s: 0.5     # a lost source is reopened this often until it works
  shm: {name: /tdh_cameras, lost_after_s: 1.0}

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
  camera_reopen_s: 0.5       # between attempts to build the source when it cannot be created
  encoder_max_age_s: 0.25    # newest encoder sample older than this: no results (fault encoder_stale)
  watchdog_period_s: 0.0     # systemd watchdog ping period; 0: half of the unit's WatchdogSec
  epipolar:                  # |y_l - y_r| of matched detections (thesis 4.2.2)
    window_frames: 150
    min_frames: 30
    degrade_px: 2.0          # windowed median above: model_degraded
    recover_px: 1.2          # below: cleared (hysteresis)
    ewma_alpha: 0.05

# In-situ calibration over the registers (thesis 3.6.2).
calibration:
  led_heights_m: [0.085, 0.185, 0.285, 0.385]
  holdout_fraction: 0.4      # frames held out for the accuracy test (thesis 6.2.1)
  target_frames: 1500        # 100 % progress
  max_frames: 20000
  min_fit_frames: 60
  max_mae_m: 0.03            # accuracy test: a larger mean error fails the calibration
  samples_dir: /var/lib/tdh-vision/calibration   # raw samples, CSV in the tdh-calib schema
  estimate_k2: true
  estimate_arm_sag: true     # arm sag (thesis 6.1.5) estimated with the cameras, linear in d2
  encoder_fit_samples: 3     # a frame's joints: a line through this many encoder samples either side
  max_pending_s: 0.5         # a frame waits this long at most for the samples after it

logging:
  level: info                # trace, debug, info, warn, error
  repeat_interval_s: 10.0    # a repeated condition is logged at most this often
