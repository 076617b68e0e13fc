# TDH Vision PLC contract: the single source of the register map.
# docs/register_map.md and docs/register_tags.csv are generated from this file
# (`tdh-regs gen-docs --map config/register_map.yaml --out docs/`) and a test
# checks that they are in sync. Edit here, then regenerate.
#
# Conventions (stated once, valid for every entry):
#  - address: 0-based protocol address in its block (input register 0 = 300001,
#    holding register 0 = 400001);
#  - 32-bit types (u32, i32, f32) use two registers, high word first
#    ("big-endian word order": the lower address holds bits 31..16);
#  - SI value = code * scale; range is in SI units and inclusive;
#  - an entry that is not `wraps: true` and not a bit field has an invalid code
#    (u16/enum 0xFFFF, i16 0x8000, u32 0xFFFFFFFF, i32 0x80000000, f32 NaN),
#    published instead of a value that is unknown, NaN or out of range.
# The `can:` section, if present, belongs to the CAN side and is not read here.
register_map:
  title: TDH Vision register map
  version: 2
  word_order: high_word_first

  # Vision -> PLC. One contiguous block from address 0: one FC04 reads it all.
  input:
    - name: status
      address: 0
      type: bits
      update: per result, and within 20 ms of any change
      description: Box status. Test results_valid AND result_counter changed before using a result.
      bits:
        - {bit: 0, name: online, description: The vision service is running and publishing.}
        - {bit: 1, name: results_valid, description: The result registers hold a valid result younger than results_max_age_s.}
        - {bit: 2, name: camera_left_ok, description: Left camera delivers frames.}
        - {bit: 3, name: camera_right_ok, description: Right camera delivers frames.}
        - {bit: 4, name: calibrated, description: An accepted stereo model is active.}
        - {bit: 5, name: target_in_reach, description: The grab point is reachable and the joint set-points are within the joint limits.}
        - {bit: 6, name: calibrating, description: In-situ calibration is collecting samples or solving.}
        - {bit: 7, name: calibration_done, description: A new calibration is solved and tested and awaits CALIB_ACCEPT or CALIB_REJECT.}
        - {bit: 8, name: calibration_failed, description: The last calibration failed (too few samples or accuracy test failed); the active model is unchanged.}
        - {bit: 9, name: model_degraded, description: 'The active model no longer fits the cameras: one was knocked or moved since calibration (degraded_cues says which cue). With health.on_degraded stop, results_valid is clear while it is set.'}
        - {bit: 10, name: plc_link_ok, description: The PLC heartbeat changed within plc_heartbeat_timeout_s.}
        - {bit: 11, name: fault, description: A fault is active; fault_code says which.}
    - name: fault_code
      address: 1
      type: enum
      update: on change
      description: Active fault with the highest priority (0 when fault is clear).
      enum:
        - {value: 0, name: NONE, description: No fault.}
        - {value: 1, name: CAMERA_LEFT_LOST, description: No frames from the left camera; reconnecting.}
        - {value: 2, name: CAMERA_RIGHT_LOST, description: No frames from the right camera; reconnecting.}
        - {value: 3, name: CAMERAS_LOST, description: No frames from either camera.}
        - {value: 4, name: NO_CALIBRATION, description: No stereo model; calibrate.}
        - {value: 5, name: MODEL_FILE_ERROR, description: The model file could not be read or written.}
        - {value: 6, name: PLC_LINK_LOST, description: The PLC heartbeat stopped changing.}
        - {value: 7, name: ENCODER_STALE, description: No encoder sample close enough to the capture time.}
        - {value: 8, name: PROCESSING_OVERRUN, description: Frames are dropped because processing is too slow.}
        - {value: 9, name: CALIBRATION_FAILED, description: The last calibration failed.}
        - {value: 10, name: INTERNAL_ERROR, description: Unexpected internal error; see the log.}
        - {value: 11, name: MODEL_DEGRADED, description: 'The stereo model no longer fits the cameras (one was knocked or moved since calibration); the journal names the cue; recalibrate.'}
        - {value: 12, name: CAMERA_PAIR_CHANGED, description: "The cameras' serial numbers are not those the model was calibrated with (a camera replaced): no results until recalibrated or CONFIRM_CAMERAS."}
        - {value: 13, name: REFERENCE_REFUSED, description: "The last CALIB_REFERENCE was refused: too few poses recorded, poses that do not constrain the arm-error polynomial, a pose whose encoders are not the survey file's, or a survey disagreeing with the images beyond what their triangulation explains there and beyond calibration.reference.bound_m (a mistyped coordinate); the journal names the pose or the survey file's line. The proposal and the active model are unchanged. Cleared by RESET_FAULTS, CALIB_START or the next CALIB_REFERENCE."}
    - name: result_counter
      address: 2
      type: u16
      wraps: true
      range: [0, 65535]
      update: per result
      description: Increments by one with every published result (wraps to 0). A changed counter is a new result.
    - name: vision_heartbeat
      address: 3
      type: u16
      wraps: true
      range: [0, 65535]
      update: 10 Hz
      description: Increments every vision_heartbeat_period_s while the box runs; a stalled value means the box is down.
    - name: grab_x
      address: 4
      type: i32
      scale: 0.0001
      unit: m
      range: [-10, 10]
      update: per result
      description: Grab point x0 (intersection of the pipe axis with the gripper plane z0 = h0), base frame {0}.
    - name: grab_y
      address: 6
      type: i32
      scale: 0.0001
      unit: m
      range: [-10, 10]
      update: per result
      description: Grab point y0, base frame {0} (towards the well).
    - name: grab_z
      address: 8
      type: i32
      scale: 0.0001
      unit: m
      range: [-10, 10]
      update: per result
      description: Grab point z0, base frame {0} (equals the gripper plane height used).
    - name: setpoint_theta1
      address: 10
      type: i32
      scale: 0.000001
      unit: rad
      range: [-6.3, 6.3]
      update: per result
      description: Joint set-point theta1 (torso) from the TDH inverse kinematics; with a surveyed arm error (arm_model SURVEYED), the joints that put the real gripper on the grab point (forward kinematics plus the fitted error).
    - name: setpoint_d2
      address: 12
      type: i32
      scale: 0.00001
      unit: m
      range: [-10, 10]
      update: per result
      description: Joint set-point d2 (radial).
    - name: setpoint_theta3
      address: 14
      type: i32
      scale: 0.000001
      unit: rad
      range: [-6.3, 6.3]
      update: per result
      description: Joint set-point theta3 (gripper arm).
    - name: axis_x
      address: 16
      type: i16
      scale: 0.0001
      range: [-1, 1]
      update: per result
      description: Pipe axis direction, unit vector x component in {0} (z component >= 0).
    - name: axis_y
      address: 17
      type: i16
      scale: 0.0001
      range: [-1, 1]
      update: per result
      description: Pipe axis direction, y component in {0}.
    - name: axis_z
      address: 18
      type: i16
      scale: 0.0001
      range: [-1, 1]
      update: per result
      description: Pipe axis direction, z component in {0}.
    - name: detection_quality
      address: 19
      type: u16
      scale: 0.0001
      range: [0, 1]
      update: per result
      description: Detection confidence, 0 (none) to 1 (both images agree along the whole pipe).
    - name: stereo_points
      address: 20
      type: u16
      range: [0, 65534]
      update: per result
      description: Number of stereo points the pipe axis was fitted to.
    - name: axis_fit_rms
      address: 21
      type: u16
      scale: 0.00001
      unit: m
      range: [0, 0.65]
      out_of_range: saturate
      update: per result
      description: RMS distance of the stereo points from the fitted axis.
    - name: capture_time
      address: 22
      type: u32
      scale: 0.001
      unit: s
      range: [0, 4294967.294]
      update: per result
      description: Capture time of the frame pair on the box's steady clock (ms resolution; wraps after 49.7 days).
    - name: data_age
      address: 24
      type: u16
      scale: 0.001
      unit: s
      range: [0, 65.534]
      out_of_range: saturate
      update: 10 Hz
      description: Age of the published result (now - capture_time) when the snapshot was made.
    - name: processing_latency
      address: 25
      type: u16
      scale: 0.0001
      unit: s
      range: [0, 6.5534]
      out_of_range: saturate
      update: per result
      description: Time from capture to publication of this result.
    - name: cmd_ack_seq
      address: 26
      type: u16
      wraps: true
      range: [0, 65535]
      update: on command
      description: command_seq of the command that cmd_state refers to.
    - name: cmd_ack_command
      address: 27
      type: enum
      initial: 0
      update: on command
      description: The command that cmd_state refers to.
      enum: &commands
        - {value: 0, name: NONE, description: No command.}
        - {value: 1, name: CALIB_START, description: "Start collecting calibration samples. param: minimum sample count (0: configured)."}
        - {value: 2, name: CALIB_DONE, description: "The sweep is finished: solve, refine and run the accuracy test. param: 0."}
        - {value: 3, name: CALIB_ACCEPT, description: "Activate and save the new model. param: 0."}
        - {value: 4, name: CALIB_REJECT, description: "Discard the new model, keep the active one. param: 0."}
        - {value: 5, name: CALIB_ABORT, description: "Stop calibrating, keep the active model. param: 0."}
        - {value: 6, name: RESET_FAULTS, description: "Clear latched faults. param: 0."}
        - {value: 7, name: CALIB_REFERENCE, description: "Record the surveyed reference poses (thesis 6.2.2) and re-solve the last calibration with the arm error they measure. Needs the sweep of a calibration since start (awaiting decision, accepted or rejected) and calibration.reference.survey_file. Executing while the PLC holds the LED tool at each taught pose (holding reference_pose = its number, reference_pose_recorded answers); when every pose is recorded, the box fits the arm-error polynomial, re-solves, and completes with a new proposal awaiting CALIB_ACCEPT, or fails with fault REFERENCE_REFUSED. param: the number of poses the PLC visits (0: every pose of the survey file)."}
        - {value: 8, name: CONFIRM_CAMERAS, description: "The cameras now fitted stand for the calibrated pair (mounted as they were): keep the model and record their serial numbers in it. Also records the pair in a model file that has none. Refused (NOT_ALLOWED_NOW) with the calibrated pair, with cameras that report no serial numbers, or without a model. Completed once the model file is written. param: 0."}
    - name: cmd_state
      address: 28
      type: enum
      initial: 0
      update: on command
      description: State of the acknowledged command.
      enum:
        - {value: 0, name: IDLE, description: No command taken since start-up.}
        - {value: 1, name: EXECUTING, description: Accepted and running.}
        - {value: 2, name: COMPLETED, description: Finished successfully.}
        - {value: 3, name: FAILED, description: Ran and failed; cmd_error says why.}
        - {value: 4, name: REFUSED, description: Not run; cmd_error says why.}
    - name: cmd_error
      address: 29
      type: enum
      initial: 0
      update: on command
      description: Why a command failed or was refused.
      enum:
        - {value: 0, name: NONE, description: No error.}
        - {value: 1, name: UNKNOWN_COMMAND, description: The command word is not supported.}
        - {value: 2, name: PARAMETER_OUT_OF_RANGE, description: command_param is outside the range of this command.}
        - {value: 3, name: NOT_ALLOWED_NOW, description: The command does not apply in the present state.}
        - {value: 4, name: BUSY, description: Another command is executing.}
        - {value: 5, name: EXECUTION_FAILED, description: The command ran and failed; see fault_code and calib_phase.}
        - {value: 6, name: ABORTED, description: Stopped by CALIB_ABORT.}
    - name: calib_phase
      address: 30
      type: enum
      initial: 0
      update: on change
      description: Phase of the in-situ calibration.
      enum:
        - {value: 0, name: IDLE, description: Not calibrating.}
        - {value: 1, name: COLLECTING, description: Pairing LED image points with forward-kinematics positions.}
        - {value: 2, name: SOLVING, description: Solving DLT/SDLT and refining the physical model.}
        - {value: 3, name: TESTING, description: Accuracy test on held-out points.}
        - {value: 4, name: AWAITING_DECISION, description: Solved and tested; waiting for CALIB_ACCEPT or CALIB_REJECT.}
        - {value: 5, name: ACCEPTED, description: The new model is active.}
        - {value: 6, name: REJECTED, description: The new model was discarded.}
        - {value: 7, name: FAILED, description: Calibration failed; the active model is unchanged.}
        - {value: 8, name: ABORTED, description: Calibration aborted; the active model is unchanged.}
    - name: calib_samples
      address: 31
      type: u16
      range: [0, 65534]
      initial: 0
      update: 10 Hz while calibrating
      description: Calibration samples (LED image pairs) accumulated so far.
    - name: calib_progress
      address: 32
      type: u16
      scale: 0.01
      unit: "%"
      range: [0, 100]
      initial: 0
      update: 10 Hz while calibrating
      description: Collection progress towards the required sample count.
    - name: accuracy_points
      address: 33
      type: u16
      range: [0, 65534]
      update: after the accuracy test
      description: Number of held-out points in the accuracy test.
    - name: accuracy_mae
      address: 34
      type: u16
      scale: 0.00001
      unit: m
      range: [0, 0.65]
      out_of_range: saturate
      update: after the accuracy test
      description: Accuracy test, mean absolute 3D error on the held-out points.
    - name: accuracy_max
      address: 35
      type: u16
      scale: 0.00001
      unit: m
      range: [0, 0.65]
      out_of_range: saturate
      update: after the accuracy test
      description: Accuracy test, largest 3D error.
    - name: accuracy_rms
      address: 36
      type: u16
      scale: 0.00001
      unit: m
      range: [0, 0.65]
      out_of_range: saturate
      update: after the accuracy test
      description: Accuracy test, RMS 3D error.
    - name: plc_heartbeat_echo
      address: 37
      type: u16
      wraps: true
      range: [0, 65535]
      update: 10 Hz
      description: The last plc_heartbeat the box received (lets the PLC measure the loop).
    - name: map_version
      address: 38
      type: u16
      range: [0, 65534]
      initial: 2
      update: constant
      description: Version of this register map; the PLC program should check it at start-up.
    - name: grab_x_f32
      address: 39
      type: f32
      unit: m
      range: [-10, 10]
      update: per result
      description: Float mirror of grab_x (IEEE 754, high word first).
    - name: grab_y_f32
      address: 41
      type: f32
      unit: m
      range: [-10, 10]
      update: per result
      description: Float mirror of grab_y.
    - name: grab_z_f32
      address: 43
      type: f32
      unit: m
      range: [-10, 10]
      update: per result
      description: Float mirror of grab_z.
    - name: degraded_cues
      address: 45
      type: bits
      update: per result, and within 20 ms of any change
      description: Which of the knock cues holds model_degraded set (the journal gives the figures). All clear while the model fits.
      bits:
        - {bit: 0, name: marker_left, description: The gripper marker is off its predicted place in the left image (health.marker); the left camera moved.}
        - {bit: 1, name: marker_right, description: The gripper marker is off its predicted place in the right image; the right camera moved.}
        - {bit: 2, name: pipe_diameter, description: The pipe's measured diameter is off the configured one (health.diameter); a camera panned.}
        - {bit: 3, name: pipe_taper, description: The pipe's measured diameter changes along it (health.taper); a camera rolled.}
        - {bit: 4, name: scene, description: The scene's own features are off their epipolar lines (health.scene); a camera tilted or rolled.}
        - {bit: 5, name: led_epipolar, description: The calibration LEDs' epipolar residual is too large (health.epipolar).}
    - name: marker_offset_left
      address: 46
      type: u16
      scale: 0.1
      unit: px
      range: [0, 6553.4]
      out_of_range: saturate
      update: per frame with the gripper marker found in both images
      description: Median distance of the gripper marker from where forward kinematics and the model put it, left image (health.marker window). Invalid before the first measurement and after a new model.
    - name: marker_offset_right
      address: 47
      type: u16
      scale: 0.1
      unit: px
      range: [0, 6553.4]
      out_of_range: saturate
      update: per frame with the gripper marker found in both images
      description: As marker_offset_left, right image.
    - name: pipe_diameter_error
      address: 48
      type: i16
      scale: 0.0001
      range: [-3.2767, 3.2767]
      out_of_range: saturate
      update: per found pipe
      description: Median of the pipe's measured diameter over detect.pipe.diameter_m, minus 1 (0.01 = 1 % too large; health.diameter window). Invalid before the first pipe and after a new model.
    - name: pipe_taper
      address: 49
      type: i16
      scale: 0.0001
      unit: 1/m
      range: [-3.2767, 3.2767]
      out_of_range: saturate
      update: per found pipe
      description: Median change of the pipe's measured diameter along it, as a fraction per metre upwards (health.taper window); about roll / baseline for a camera rolled since calibration. Invalid before the first pipe and after a new model.
    - name: pipe_diameter_active
      address: 50
      type: u16
      scale: 0.0001
      unit: m
      range: [0.02, 0.5]
      update: on change
      description: The pipe diameter the detector looks for now (echo of pipe_diameter once the detector is rebuilt for it, else detect.pipe.diameter_m of vision.yaml).
    - name: pipe_diameter_measured
      address: 51
      type: u16
      scale: 0.0001
      unit: m
      range: [0.0, 0.5]
      update: per frame
      description: 3-D diameter of the last pipe seen, the job's or another size (a stand of another size is reported as no pipe; this says which size it was). Invalid when no pipe was measured.
    - name: band_contrast
      address: 52
      type: u16
      unit: DN
      range: [0, 254]
      out_of_range: saturate
      update: per frame
      description: Band-to-deck contrast of the last frame pair (grey levels of the deck beside the pipe minus the pipe's, the lower of the two images; of the clearest band when no pipe was found). Below about 15 the detector cannot be relied on. Invalid when the images could not be read, and during a calibration.
    - name: exposure_left
      address: 53
      type: enum
      update: per frame
      description: Exposure state of the left camera, for its exposure control and for the operator.
      enum: &exposure_states
        - {value: 0, name: OK, description: The image uses the range without clipping.}
        - {value: 1, name: UNDER, description: The bright end stays below a quarter of the range; raise exposure or gain.}
        - {value: 2, name: OVER, description: More than 2 % of the image is saturated; lower exposure or gain.}
    - name: exposure_right
      address: 54
      type: enum
      update: per frame
      description: Exposure state of the right camera.
      enum: *exposure_states
    - name: camera_model
      address: 55
      type: enum
      update: on change of the active model
      description: The camera model of the active model, as the calibration chose it by evidence (the model file's choice records why).
      enum:
        - {value: 0, name: NONE, description: No model.}
        - {value: 1, name: DLT, description: "The two DLTs of thesis 3.3 (one 3x4 matrix per camera)."}
        - {value: 2, name: SDLT, description: "The stereo DLT of thesis 3.4."}
        - {value: 3, name: REFINED, description: "The physical model: both cameras' focal lengths, principal points, distortion and poses."}
    - name: arm_model
      address: 56
      type: enum
      update: on change of the active model
      description: The arm-error model the active model's camera poses were solved with (thesis 6.1.5, 6.2.2).
      enum:
        - {value: 0, name: NONE, description: "No arm term: the calibration took forward kinematics as the LEDs' true positions."}
        - {value: 1, name: IN_SITU_SAG, description: "A drop linear in the retraction, estimated with the cameras from the sweep (the evidence measured it)."}
        - {value: 2, name: SURVEYED, description: "The arm-error polynomial fitted to surveyed reference points (CALIB_REFERENCE); the set-points compensate it."}
    - name: arm_model_uncertainty
      address: 57
      type: u16
      scale: 0.00001
      unit: m
      range: [0, 0.65534]
      out_of_range: saturate
      update: on change of the active model
      description: "Standard uncertainty of the active arm model at its largest: IN_SITU_SAG, the drop's jackknife standard error over the blocks of the sweep at full retraction; SURVEYED, the polynomial's leave-one-pose-out prediction RMS. Invalid with arm_model NONE or without a model."
    - name: reference_pose_recorded
      address: 58
      type: u16
      range: [0, 65534]
      update: within one frame of recording a pose
      description: "During CALIB_REFERENCE: the number of the taught pose the box recorded last (the PLC moves on once it equals the reference_pose it holds); 0 before the first. Invalid when no reference step has run since start."
    - name: reference_accuracy
      address: 59
      type: u16
      scale: 0.00001
      unit: m
      range: [0, 0.65534]
      out_of_range: saturate
      update: on change of the proposal or the active model
      description: "Mean 3-D error at the surveyed reference points of the proposal awaiting a decision, else of the active model: their pixels triangulated against the survey, a test independent of the arm's error, beside the FK hold-out of accuracy_mae. Invalid without a surveyed arm model."
    - name: modbus_writes_refused
      address: 60
      type: u16
      wraps: true
      range: [0, 65535]
      update: within 0.1 s of a refusal
      description: Writes (FC06, FC16) refused with exception 01 because the client's address is not in modbus_tcp.write_clients; nothing of them was written. Counts since start, wraps. A rising value means a host on the network is writing that should not (the log names it).
    - name: modbus_connections_refused
      address: 61
      type: u16
      wraps: true
      range: [0, 65535]
      update: within 0.1 s of a refusal
      description: Modbus TCP connections closed at once, because max_clients or max_clients_per_address was reached or the address may neither read nor write. Counts since start, wraps.
    - name: camera_images_unpaired
      address: 63
      type: u16
      wraps: true
      range: [0, 65535]
      update: per frame
      description: GigE Vision images dropped because no image of the other camera was taken within camera.gige.max_skew_ms of them. Counts since start, wraps. A steady rise means the cameras are not triggered together (wiring, trigger_line) or one drops images. 0 for other camera sources.
    - name: camera_images_incomplete
      address: 64
      type: u16
      wraps: true
      range: [0, 65535]
      update: per frame
      description: GigE Vision images dropped because packets were missing (either camera). Counts since start, wraps. A steady rise means the camera network drops packets (packet_size, packet_delay_ns, net.core.rmem_max, cabling). 0 for other camera sources.

  # PLC -> vision. Write with FC16 (FC06 for single 16-bit entries).
  holding:
    - name: plc_heartbeat
      address: 0
      type: u16
      access: RW
      wraps: true
      range: [0, 65535]
      initial: 0
      update: every PLC scan (at least 10 Hz)
      description: Change every scan (e.g. +1). Drives plc_link_ok; commands are taken only while the link is ok.
    - name: command
      address: 1
      type: enum
      access: RW
      initial: 0
      update: on command
      description: Command word; taken when command_seq changes. Write command and command_param first or in the same FC16 as command_seq.
      enum: *commands
    - name: command_seq
      address: 2
      type: u16
      access: RW
      wraps: true
      range: [0, 65535]
      initial: 0
      update: on command
      description: Command sequence number; write a new value (e.g. +1) to issue the command.
    - name: command_param
      address: 3
      type: i32
      access: RW
      range: [-1000000, 1000000]
      initial: 0
      update: on command
      description: Parameter of the command (see the command list); 0 when unused.
    - name: encoder_theta1
      address: 5
      type: i32
      scale: 0.000001
      unit: rad
      access: RW
      range: [-6.3, 6.3]
      update: every PLC scan (10 ms recommended)
      description: Measured torso angle theta1. Write theta1, d2, theta3 and encoder_counter in one FC16.
    - name: encoder_d2
      address: 7
      type: i32
      scale: 0.00001
      unit: m
      access: RW
      range: [-10, 10]
      update: every PLC scan
      description: Measured radial position d2.
    - name: encoder_theta3
      address: 9
      type: i32
      scale: 0.000001
      unit: rad
      access: RW
      range: [-6.3, 6.3]
      update: every PLC scan
      description: Measured gripper arm angle theta3.
    - name: encoder_counter
      address: 11
      type: u16
      access: RW
      wraps: true
      range: [0, 65535]
      initial: 0
      update: every PLC scan
      description: Increment with every new encoder sample (once per scan). Without encoder_time the box times samples by fitting the counter to the scan period under their arrivals.
    - name: encoder_time
      address: 12
      type: u32
      scale: 0.001
      unit: s
      access: RW
      range: [0, 4294967.294]
      update: every PLC scan (optional)
      description: PLC clock (ms) of the scan that latched this encoder sample. Optional; if written, the box times every sample by it (clock offset from the earliest arrivals), which removes network jitter and survives skipped or stretched scans; otherwise it fits the counter to a fixed scan period.
    - name: gripper_height
      address: 14
      type: i32
      scale: 0.0001
      unit: m
      access: RW
      range: [-5, 5]
      update: on change
      description: Height h0 of the gripper plane z0 = h0 in {0}. Invalid (never written) = the configured default.
    - name: holding_map_version
      address: 16
      type: u16
      access: R
      range: [0, 65534]
      initial: 2
      update: constant
      description: Copy of map_version readable with FC03, for PLCs that cannot read input registers. Read-only (writes get exception 02).
    - name: pipe_diameter
      address: 17
      type: u16
      scale: 0.0001
      unit: m
      access: RW
      range: [0.05, 0.14]
      update: on job change
      description: Diameter of the pipe of this job (tubing 0.0603, 0.0730, 0.0889 m; drill pipe 0.1143, 0.1270 m). Writes outside the range get exception 03. The box rebuilds its detector for it in the background, publishing no results meanwhile; pipe_diameter_active echoes it once in use. Invalid (never written) = detect.pipe.diameter_m of vision.yaml.
    - name: reference_pose
      address: 19
      type: u16
      access: RW
      range: [0, 1000]
      update: on change
      description: "During CALIB_REFERENCE: the number (1, 2, ...) of the taught pose at which the PLC holds the LED tool still, in the survey file's order of poses; 0 while moving. Write it only once the robot is at rest at the pose, and 0 before moving on."

# CAN side of the contract (owned by the CAN transport; read by
# tdh::plc::load_can_map, documented in docs/register_map_can.md and
# docs/register_map.dbc, both generated by `tdh-regs can docs`).
# Every signal carries the register entry of the same name, in the same SI
# unit. Bits follow the DBC convention: bit n = bit n % 8 of byte n / 8;
# intel signals start at their LSB, motorola signals at their MSB.
# Defaults: byte_order intel, signed for entries with negative range, scale
# and range of the entry. A frame's period_ms is its cycle; send_on_change
# entries also send it at once.
can:
  bitrate: 500000
  frames:
    # ---- vision -> PLC ----
    - name: vision_result_grab
      id: 0x180
      direction: tx
      dlc: 8
      period_ms: 100
      send_on_change: [result_counter]
      description: Grab point in {0} (0.5 mm steps) with the result counter that pairs it with vision_result_joints.
      signals:
        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0005, unit: m}
        - {name: grab_y, start_bit: 16, length: 16, scale: 0.0005, unit: m}
        - {name: grab_z, start_bit: 32, length: 16, scale: 0.0005, unit: m}
        - {name: result_counter, start_bit: 48, length: 16}
    - name: vision_result_joints
      id: 0x181
      direction: tx
      dlc: 8
      period_ms: 100
      send_on_change: [result_counter]
      description: Joint set-points from the inverse kinematics (0.2 mrad, 0.5 mm steps) with the result counter.
      signals:
        - {name: setpoint_theta1, start_bit: 0, length: 16, scale: 0.0002, unit: rad}
        - {name: setpoint_d2, start_bit: 16, length: 16, scale: 0.0005, unit: m}
        - {name: setpoint_theta3, start_bit: 32, length: 16, scale: 0.0002, unit: rad}
        - {name: result_counter, start_bit: 48, length: 16}
    - name: vision_result_axis
      id: 0x182
      direction: tx
      dlc: 8
      period_ms: 100
      send_on_change: [result_counter]
      description: Pipe axis direction and detection quality, with the low byte of the result counter.
      signals:
        - {name: axis_x, start_bit: 0, length: 16, scale: 0.0001}
        - {name: axis_y, start_bit: 16, length: 16, scale: 0.0001}
        - {name: axis_z, start_bit: 32, length: 16, scale: 0.0001}
        - {name: detection_quality, start_bit: 48, length: 8, scale: 0.004}
        - {name: result_counter, start_bit: 56, length: 8}
    - name: vision_status
      id: 0x190
      direction: tx
      dlc: 8
      period_ms: 100
      send_on_change: [status, fault_code, cmd_ack_seq, cmd_state]
      description: Status bits, fault and command acknowledgement, big-endian (Motorola) for PLCs that prefer it.
      signals:
        - {name: status, start_bit: 7, length: 16, byte_order: motorola}
        - {name: fault_code, start_bit: 23, length: 8, byte_order: motorola}
        - {name: cmd_ack_seq, start_bit: 31, length: 16, byte_order: motorola}
        - {name: cmd_ack_command, start_bit: 47, length: 8, byte_order: motorola}
        - {name: cmd_state, start_bit: 55, length: 4, byte_order: motorola}
        - {name: cmd_error, start_bit: 51, length: 4, byte_order: motorola}
        - {name: calib_phase, start_bit: 63, length: 8, byte_order: motorola}
    - name: vision_calibration
      id: 0x191
      direction: tx
      dlc: 8
      period_ms: 500
      description: Calibration progress and the accuracy test of the active model.
      signals:
        - {name: calib_samples, start_bit: 0, length: 16}
        - {name: calib_progress, start_bit: 16, length: 8, scale: 0.5}
        - {name: accuracy_mae, start_bit: 24, length: 16}
        - {name: accuracy_max, start_bit: 40, length: 16}
        - {name: accuracy_points, start_bit: 56, length: 8, range: [0, 254]}
    - name: vision_accuracy
      id: 0x192
      direction: tx
      dlc: 2
      period_ms: 500
      description: RMS of the accuracy test of the active model, which a PLC's accept rule needs beside the mean and the maximum of vision_calibration.
      signals:
        - {name: accuracy_rms, start_bit: 0, length: 16}
    - name: vision_image_quality
      id: 0x193
      direction: tx
      dlc: 7
      period_ms: 100
      description: Image quality of the last frame pair and the pipe size, so that a camera driver or the PLC on CAN can see why a frame gave no pipe.
      signals:
        - {name: band_contrast, start_bit: 0, length: 8}
        - {name: exposure_left, start_bit: 8, length: 4}
        - {name: exposure_right, start_bit: 12, length: 4}
        - {name: pipe_diameter_active, start_bit: 16, length: 16}
        - {name: pipe_diameter_measured, start_bit: 32, length: 16}
        - {name: result_counter, start_bit: 48, length: 8}
    - name: vision_model
      id: 0x194
      direction: tx
      dlc: 6
      period_ms: 500
      send_on_change: [camera_model, arm_model]
      description: Which camera and arm models are active (the calibration's choice), the arm model's uncertainty and the accuracy at the surveyed reference points.
      signals:
        - {name: camera_model, start_bit: 0, length: 8}
        - {name: arm_model, start_bit: 8, length: 8}
        - {name: arm_model_uncertainty, start_bit: 16, length: 16}
        - {name: reference_accuracy, start_bit: 32, length: 16}
    - name: vision_reference
      id: 0x195
      direction: tx
      dlc: 2
      period_ms: 500
      send_on_change: [reference_pose_recorded]
      description: "During CALIB_REFERENCE: the taught pose the box recorded last (the answer to plc_reference: move on once it equals the pose sent); invalid before a reference step."
      signals:
        - {name: reference_pose_recorded, start_bit: 0, length: 16}
    - name: vision_heartbeat
      id: 0x701
      direction: tx
      dlc: 8
      period_ms: 100
      description: Box heartbeat; vision_heartbeat changes every 100 ms while the box runs.
      signals:
        - {name: vision_heartbeat, start_bit: 0, length: 16}
        - {name: plc_heartbeat_echo, start_bit: 16, length: 16}
        - {name: data_age, start_bit: 32, length: 16}
        - {name: map_version, start_bit: 48, length: 16}
    # ---- PLC -> vision ----
    - name: plc_command
      id: 0x100
      direction: rx
      dlc: 7
      description: Command with its sequence number; the box takes it when command_seq changes and acknowledges in vision_status.
      signals:
        - {name: command, start_bit: 0, length: 8}
        - {name: command_seq, start_bit: 8, length: 16}
        - {name: command_param, start_bit: 24, length: 32}
    - name: plc_encoder
      id: 0x110
      direction: rx
      dlc: 8
      period_ms: 10
      description: Encoder feedback (0.2 mrad, 0.5 mm steps) with its sample counter; the box times the samples by the counter (one per scan at a fixed period) under their arrivals.
      signals:
        - {name: encoder_theta1, start_bit: 0, length: 16, scale: 0.0002, unit: rad}
        - {name: encoder_d2, start_bit: 16, length: 16, scale: 0.0005, unit: m}
        - {name: encoder_theta3, start_bit: 32, length: 16, scale: 0.0002, unit: rad}
        - {name: encoder_counter, start_bit: 48, length: 16}
    - name: plc_setup
      id: 0x120
      direction: rx
      dlc: 2
      description: Gripper plane height h0 (0.5 mm steps); send on change.
      signals:
        - {name: gripper_height, start_bit: 0, length: 16, scale: 0.0005, unit: m}
    - name: plc_job
      id: 0x130
      direction: rx
      dlc: 2
      description: The job's pipe diameter (0.1 mm steps), as holding pipe_diameter (the same range and refusals); send on job change.
      signals:
        - {name: pipe_diameter, start_bit: 0, length: 16, scale: 0.0001, unit: m}
    - name: plc_reference
      id: 0x131
      direction: rx
      dlc: 2
      description: "During CALIB_REFERENCE: the taught pose at which the LED tool is held still, as holding reference_pose (0 while moving); send on change."
      signals:
        - {name: reference_pose, start_bit: 0, length: 16}
    - name: plc_heartbeat
      id: 0x702
      direction: rx
      dlc: 2
      period_ms: 100
      description: PLC heartbeat; change it every scan. Drives plc_link_ok like the Modbus heartbeat.
      signals:
        - {name: plc_heartbeat, start_bit: 0, length: 16}
