#pragma once
// Names of the register-map entries that the box and the soft PLC use in
// code. config/register_map.yaml defines them; load_register_map() checks
// that every name here exists, so a renamed entry fails at load time.
#include <array>
#include <string_view>

namespace tdh::plc::names {

// ---- input block (vision -> PLC) ----
inline constexpr std::string_view status = "status";  // bit field, bits below
inline constexpr std::string_view bit_online = "online";
inline constexpr std::string_view bit_results_valid = "results_valid";
inline constexpr std::string_view bit_camera_left_ok = "camera_left_ok";
inline constexpr std::string_view bit_camera_right_ok = "camera_right_ok";
inline constexpr std::string_view bit_calibrated = "calibrated";
inline constexpr std::string_view bit_target_in_reach = "target_in_reach";
inline constexpr std::string_view bit_calibrating = "calibrating";
inline constexpr std::string_view bit_calibration_done = "calibration_done";
inline constexpr std::string_view bit_calibration_failed = "calibration_failed";
inline constexpr std::string_view bit_model_degraded = "model_degraded";
inline constexpr std::string_view bit_plc_link_ok = "plc_link_ok";
inline constexpr std::string_view bit_fault = "fault";
inline constexpr std::string_view fault_code = "fault_code";  // enum FaultCode
inline constexpr std::string_view result_counter = "result_counter";
inline constexpr std::string_view vision_heartbeat = "vision_heartbeat";
inline constexpr std::string_view grab_x = "grab_x";  // m, frame {0}
inline constexpr std::string_view grab_y = "grab_y";
inline constexpr std::string_view grab_z = "grab_z";
inline constexpr std::string_view setpoint_theta1 = "setpoint_theta1";  // rad
inline constexpr std::string_view setpoint_d2 = "setpoint_d2";          // m
inline constexpr std::string_view setpoint_theta3 = "setpoint_theta3";  // rad
inline constexpr std::string_view axis_x = "axis_x";  // unit vector, frame {0}
inline constexpr std::string_view axis_y = "axis_y";
inline constexpr std::string_view axis_z = "axis_z";
inline constexpr std::string_view detection_quality = "detection_quality";  // 0..1
inline constexpr std::string_view stereo_points = "stereo_points";
inline constexpr std::string_view axis_fit_rms = "axis_fit_rms";  // m
inline constexpr std::string_view capture_time = "capture_time";  // s, box steady clock
inline constexpr std::string_view data_age = "data_age";          // s
inline constexpr std::string_view processing_latency = "processing_latency";  // s
inline constexpr std::string_view cmd_ack_seq = "cmd_ack_seq";
inline constexpr std::string_view cmd_ack_command = "cmd_ack_command";  // enum Command
inline constexpr std::string_view cmd_state = "cmd_state";              // enum CommandState
inline constexpr std::string_view cmd_error = "cmd_error";              // enum CommandError
inline constexpr std::string_view calib_phase = "calib_phase";          // enum CalibPhase
inline constexpr std::string_view calib_samples = "calib_samples";
inline constexpr std::string_view calib_progress = "calib_progress";  // percent
inline constexpr std::string_view accuracy_points = "accuracy_points";
inline constexpr std::string_view accuracy_mae = "accuracy_mae";  // m
inline constexpr std::string_view accuracy_max = "accuracy_max";
inline constexpr std::string_view accuracy_rms = "accuracy_rms";
inline constexpr std::string_view plc_heartbeat_echo = "plc_heartbeat_echo";
inline constexpr std::string_view map_version = "map_version";
// Optional diagnostics of the Modbus TCP server's access control (published
// by the server when the map has them; not in input_names).
inline constexpr std::string_view modbus_writes_refused = "modbus_writes_refused";
inline constexpr std::string_view modbus_connections_refused = "modbus_connections_refused";
// Optional figures of the model's health (the knock cues behind
// model_degraded; written when the map has them, not in input_names).
inline constexpr std::string_view degraded_cues = "degraded_cues";  // bits, below
inline constexpr std::string_view bit_cue_marker_left = "marker_left";
inline constexpr std::string_view bit_cue_marker_right = "marker_right";
inline constexpr std::string_view bit_cue_pipe_diameter = "pipe_diameter";
inline constexpr std::string_view bit_cue_pipe_taper = "pipe_taper";
inline constexpr std::string_view bit_cue_scene = "scene";
inline constexpr std::string_view bit_cue_led_epipolar = "led_epipolar";
inline constexpr std::string_view marker_offset_left = "marker_offset_left";    // px
inline constexpr std::string_view marker_offset_right = "marker_offset_right";  // px
inline constexpr std::string_view pipe_diameter_error = "pipe_diameter_error";  // fraction
inline constexpr std::string_view pipe_taper = "pipe_taper";                    // fraction per m
// Optional diagnostics of a GigE Vision camera pair (published when the map
// has them; not in input_names).
inline constexpr std::string_view camera_images_unpaired = "camera_images_unpaired";
inline constexpr std::string_view camera_images_incomplete = "camera_images_incomplete";
// Optional: the active model's camera and arm models (the calibration's
// choice) and the surveyed reference step (CALIB_REFERENCE); written when
// the map has them, not in input_names.
inline constexpr std::string_view camera_model = "camera_model";                    // enum
inline constexpr std::string_view arm_model = "arm_model";                          // enum
inline constexpr std::string_view arm_model_uncertainty = "arm_model_uncertainty";  // m
inline constexpr std::string_view reference_pose_recorded = "reference_pose_recorded";
inline constexpr std::string_view reference_accuracy = "reference_accuracy";  // m
// Optional image-quality and pipe-size figures (published when the map has
// them; not in input_names).
inline constexpr std::string_view pipe_diameter_active = "pipe_diameter_active";      // m
inline constexpr std::string_view pipe_diameter_measured = "pipe_diameter_measured";  // m
inline constexpr std::string_view band_contrast = "band_contrast";                    // DN
inline constexpr std::string_view exposure_left = "exposure_left";                    // enum ExposureState
inline constexpr std::string_view exposure_right = "exposure_right";

// ---- holding block (PLC -> vision) ----
inline constexpr std::string_view plc_heartbeat = "plc_heartbeat";
inline constexpr std::string_view command = "command";  // enum Command
inline constexpr std::string_view command_seq = "command_seq";
inline constexpr std::string_view command_param = "command_param";
inline constexpr std::string_view encoder_theta1 = "encoder_theta1";  // rad
inline constexpr std::string_view encoder_d2 = "encoder_d2";          // m
inline constexpr std::string_view encoder_theta3 = "encoder_theta3";  // rad
inline constexpr std::string_view encoder_counter = "encoder_counter";
inline constexpr std::string_view encoder_time = "encoder_time";  // s, PLC clock (optional)
inline constexpr std::string_view gripper_height = "gripper_height";  // m, h0 of the plane z0 = h0
// Optional (CALIB_REFERENCE): the taught pose the tool is held at, 0 while moving.
inline constexpr std::string_view reference_pose = "reference_pose";
// Optional: the job's pipe size (absent from a map: detect.pipe.diameter_m).
inline constexpr std::string_view pipe_diameter = "pipe_diameter";    // m

inline constexpr std::array<std::string_view, 32> input_names{
    status, fault_code, result_counter, vision_heartbeat, grab_x, grab_y, grab_z,
    setpoint_theta1, setpoint_d2, setpoint_theta3, axis_x, axis_y, axis_z, detection_quality,
    stereo_points, axis_fit_rms, capture_time, data_age, processing_latency, cmd_ack_seq,
    cmd_ack_command, cmd_state, cmd_error, calib_phase, calib_samples, calib_progress,
    accuracy_points, accuracy_mae, accuracy_max, accuracy_rms, plc_heartbeat_echo, map_version};
inline constexpr std::array<std::string_view, 12> status_bits{
    bit_online, bit_results_valid, bit_camera_left_ok, bit_camera_right_ok, bit_calibrated,
    bit_target_in_reach, bit_calibrating, bit_calibration_done, bit_calibration_failed,
    bit_model_degraded, bit_plc_link_ok, bit_fault};
inline constexpr std::array<std::string_view, 10> holding_names{
    plc_heartbeat, command, command_seq, command_param, encoder_theta1, encoder_d2,
    encoder_theta3, encoder_counter, encoder_time, gripper_height};

}  // namespace tdh::plc::names
