# The product contract with one-letter descriptions (11 kB, within the
# register_map target's -max_len of 16 kB, which the 23 kB product map is
# not): every entry the box needs, and a CAN section with tx and rx frames,
# send_on_change, motorola signals and a range override.
register_map:
  title: compact
  version: 2
  word_order: high_word_first
  input:
    - {name: status, address: 0, type: bits, update: x, description: d, bits: [{bit: 0, name: online, description: d}, {bit: 1, name: results_valid, description: d}, {bit: 2, name: camera_left_ok, description: d}, {bit: 3, name: camera_right_ok, description: d}, {bit: 4, name: calibrated, description: d}, {bit: 5, name: target_in_reach, description: d}, {bit: 6, name: calibrating, description: d}, {bit: 7, name: calibration_done, description: d}, {bit: 8, name: calibration_failed, description: d}, {bit: 9, name: model_degraded, description: d}, {bit: 10, name: plc_link_ok, description: d}, {bit: 11, name: fault, description: d}]}
    - {name: fault_code, address: 1, type: enum, update: x, description: d, enum: [{value: 0, name: NONE, description: d}, {value: 1, name: CAMERA_LEFT_LOST, description: d}, {value: 2, name: CAMERA_RIGHT_LOST, description: d}, {value: 3, name: CAMERAS_LOST, description: d}, {value: 4, name: NO_CALIBRATION, description: d}, {value: 5, name: MODEL_FILE_ERROR, description: d}, {value: 6, name: PLC_LINK_LOST, description: d}, {value: 7, name: ENCODER_STALE, description: d}, {value: 8, name: PROCESSING_OVERRUN, description: d}, {value: 9, name: CALIBRATION_FAILED, description: d}, {value: 10, name: INTERNAL_ERROR, description: d}]}
    - {name: result_counter, address: 2, type: u16, wraps: true, range: [0, 65535], update: x, description: d}
    - {name: vision_heartbeat, address: 3, type: u16, wraps: true, range: [0, 65535], update: x, description: d}
    - {name: grab_x, address: 4, type: i32, scale: 0.0001, unit: m, range: [-10, 10], update: x, description: d}
    - {name: grab_y, address: 6, type: i32, scale: 0.0001, unit: m, range: [-10, 10], update: x, description: d}
    - {name: grab_z, address: 8, type: i32, scale: 0.0001, unit: m, range: [-10, 10], update: x, description: d}
    - {name: setpoint_theta1, address: 10, type: i32, scale: 1.0e-06, unit: rad, range: [-6.3, 6.3], update: x, description: d}
    - {name: setpoint_d2, address: 12, type: i32, scale: 1.0e-05, unit: m, range: [-10, 10], update: x, description: d}
    - {name: setpoint_theta3, address: 14, type: i32,scale : 1.0e-06, unit: rad, range: [-6.3, 6.3], update: x, description: d}
    - {name: axis_x, address: 16, type: i16, scale: 0.0001, range: [-1, 1], update: x, description: d}
    - {name: axis_y, address: 17, type: i16, scale: 0.0001, range: [-1, 1], update: x, description: d}
    - {name: axis_z, address: 18, type: i16, scale: 0.0001, range: [-1, 1], update: x, description: d}
    - {name: detection_quality, address: 19, type: u16, scale: 0.0001, range: [0, 1], update: x, description: d}
    - {name: stereo_points, address: 20, type: u16, range: [0, 65534], update: x, description: d}
    - {name: axis_fit_rms, address: 21, type: u16, scale: 1.0e-05, unit: m, range: [0, 0.65], out_of_range: saturate, update: x, description: d}
    - {name: capture_time, address: 22, type: u32, scale: 0.001, unit: s, range: [0, 4294967.294], update: x, description: d}
    - {name: data_age, address: 24, type: u16, scale: 0.001, unit: s, range: [0, 65.534], out_of_range: saturate, update: x, description: d}
    - {name: processing_latency, address: 25, type: u16, scale: 0.0001, unit: s, range: [0, 6.5534], out_of_range: saturate, update: x, description: d}
    - {name: cmd_ack_seq, address: 26, type: u16, wraps: true, range: [0, 65535], update: x, description: d}
    - {name: cmd_ack_command, address: 27, type: enum, initial: 0, update: x, description: d, enum: [{value: 0, name: NONE, description: d}, {value: 1, name: CALIB_START, description: d}, {value: 2, name: CALIB_DONE, description: d}, {value: 3, name: CALIB_ACCEPT, description: d}, {value: 4, name: CALIB_REJECT, description: d}, {value: 5, name: CALIB_ABORT, description: d}, {value: 6, name: RESET_FAULTS, description: d}]}
    - {name: cmd_state, address: 28, type: enum, initial: 0, update: x, description: d, enum: [{value: 0, name: IDLE, description: d}, {value: 1, name: EXECUTING, description: d}, {value: 2, name: COMPLETED, description: d}, {value: 3, name: FAILED, description: d}, {value: 4, name: REFUSED, description: d}]}
    - {name: cmd_error, address: 29, type: enum, initial: 0, update: x, description: d, enum: [{value: 0, name: NONE, description: d}, {value: 1, name: UNKNOWN_COMMAND, description: d}, {value: 2, name: PARAMETER_OUT_OF_RANGE, description: d}, {value: 3, name: NOT_ALLOWE!D_NOW, description: d}, {value: 4, name: BUSY, description: d}, {value: 5, name: EXECUTION_FAILED, description: d}, {value: 6, name: ABORTED, description: d}]}
    - {name: calib_phase, address: 30, type: enum, initial: 0, update: x, description: d, enum: [{value: 0, name: IDLE, description: d슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬슬}, {value: 1, name: COLLECTING, description: d}, {value: 2, name: SOLVING, description: d}, {value: 3, name: TESTING, description: d}, {value: 4, name: AWAITING_DECISION, description: dККККККККККККККККККК}, {value: 5, name: ACCEPTED, description: d}, {value: 6, name: REJECTED, description: d}, {value: 7, name: FAILED, description: d}, {value: 8, name: ABORTED, description: d}]}
    - {name: calib_samples, address: 31, type: u16, range: [0, 65534], initial: 0, update: x, description: d}
    - {name: calib_progress, address: 32, type: u16, scale: 0.01, unit: '%', range: [0, 100], initial: 0, update: x, description: d}
    - {name: accuracy_points, address: 33, type: u16, range: [0, 65534], update: x, description: d}
    - {name: accuracy_mae, address: 34, type: u16, scale: 1.0e-05, unit: m, range: [0, 0.65], out_of_range: saturate, update: x, description: d}
    - {name: accuracy_max, address: 35, type: u16, scale: 1.0e-05, unit: m, range: [0, 0.65], out_of_range: saturate, update: x, description: d}
    - {name: accuracy_rms, address: 36, type: u16, scale: 1.0e-05, unit: m, range: [0, 0.65], out_of_range: saturate, update: x, description: d}
    - {name: plc_heartbeat_echo, address: 37, type: u16, wraps: true, range: [0, 65535], update: x, description: d}
    - {name: map_version, address: 38, type: u16, range: [0, 65534], initial: 2, update: x, description: d}
    - {name: grab_x_f32, address: 39, type: f32, unit: m, range: [-10, 10], update: x, description: d}
    - {name: grab_y_f32, address: 41, type: f32, unit: m, range: [-10, 10], update: x, description: d}
    - {name: grab_z_f32, address: 43, type: f32, unit: m, range: [-10, 10], update: x, description: d}
    - {name: modbus_writes_refused, address: 60, type: u16, wraps: true, range: [0, 65535], update: x, description: d}
    - {name: modbus_connections_refused, address: 61, type: u32, wraps: true, range: [0, 65535], update: x, description: d}
  holding:
    - {name: plc_heartbeat, address: 0, type: u16, access: RW, wraps: true, range: [0, 65535], initial: 0, update: x, description: d}
    - {name: command, address: 1, type: enum, access: RW, initial: 0, update: x, description: d, enum: [{value: 0, name: NONE, description: d}, {value: 1, name: CALIB_START, description: d}, {value: 2, name: CALIB_DONE, description: d}, {value: 3, name: CALIB_ACCEPT, description: d}, {value: 4, name: CALIB_REJECT, description: d}, {value: 5, name: CALIB_ABORT, description: d}, {value: 6, name: RESET_FAULTS, description: d}]}
    - {name: command_seq, address: 2, type: u16, access: RW, wraps: true, range: [0, 65535], initial: 0, update: x, description: d}
    - {name: command_param, address: 3, type: i32, access: RW, range: [-1000000, 1000000], initial: 0, update: x, description: d}
    - {name: encoder_theta1, address: 5, type: i32, scale: 1.0e-06, unit: rad, access: RW, range: [-6.3, 6.3], update: x, description: d}
    - {name: encoder_d2, address: 7, type: i32, scale: 1.0e-05, unit: m, access: RW, range: [-10, 10], update: x, description: d}
    - {name: encoder_theta3, address: 9, type: i32, scale: 1.0e-06, unit: rad, access: RW, range: [-6.3, 6.3], update: x, description: d}
    - {name: encoder_counter, address: 11, type: u16, access: RW, wraps: true, range: [0, 65535], initial: 0, update: x, description: d}
    - {name: encoder_time, address: 12, type: u32, scale: 0.001, unit: s, access: RW, range: [0, 4294967.294], update: x, description: d}
    - {name: gripper_height, address: 14, type: i32, scale: 0.0001, unit: m, access: RW, range: [-5, 5], update: x, description: d}
    - {name: holding_map_version, address: 17, type: u16, access: R, range: [0, 65534], initial: 2, update: x, description: d}
can:
  bitrate: 500000
  frames:
    - {name: vision_result_grab, id: 384, direction: tx, dlc: 8, period_ms: 100, send_on_change: [result_counter], description: d, signals: [{name: grab_x, start_bit: 0, length: 16, scale: 0.0005, unit: m}, {name: grab_y, start_bit: 16, length: 16, scale: 0.0005, unit: m}, {name: grab_z, start_bit: 51, length: 16, scale: 0.0005, unit: m}, {name: result_counter, start_bit: 48, length: 16}]}
    - {name: vision_status, id: 400, direction: tx, dlc: 8, period_ms: 100, send_on_change: [status, fault_code, cmd:
   e,幼幼鮑_ack_seq, cmd_state], description: d, signals: [{name: status, start_bit: 7, length: 16, byte_order: motorola}, {name: fault_code, start_bit: 23, length: 8, byte_order: motorola}, {name: cmd_ack_seq, start_bit: 31, length: 16, byte_order: motorola}, {name: cmd_ack_command, start_bit: 47, length: 8, byte_order: motorola}, {name: cmd_state, start_bit: 55, length: 4, byte_order: motorola}, {name: cmd_error, start_bit: 51, length: 4, byte_order: motorola}, {name: calib_phase, start_bit: 63, length: 8, byte_order: motorola}]}
    - {name: vision_calibration, id: 401, direction: tx, dlc: 8, period_ms: 500, description: d, signals: [{name: calib_samples, start_bit: 0, length: 16}, {name: calib_progress, start_bit: 32, length: 8, scale: 0.5}, {name: accuracy_mae, start_bit: 24, length: 16}, {name: accuracy_max, start_bit: 40, length: 16}, {name: accuracy_points, start_bit: 56, length: 8, range: [0, 254]}]}
    - {name: vision_accuracy, id: 402, direction: tx, dlc: 2, period_ms: 500, description: d, signals: [{name: accuracy_rms, start_bit: 0, length: 16}]}
    - {name: plc_command, id: 256, direction: rx, dlc: 7, description: d, signals: [{name: command, start_bit: 0, length: 8}, {name: command_seq, start_bit: 8, length: 16}, {name: command_param, start_bit: 24, length: 32}]}
    - {name: plc_encoder, id: 272, direction: rx, dlc: 8, period_ms: 10, description: d, signals: [{name: encoder_theta1, start_bit: 0, length: 16, scale: 0.0002, unit: rad}, {name: encoder_d2, start_bit: 16, length: 16, scale: 0.0005, unit: m}, {name: encoder_theta3, start_bit: 32, length: 16, scale: 0.0002, unit: rad}, {name: encoder_counter, start_bit: 48, length: 16}]}
