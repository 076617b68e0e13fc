#pragma once
// What the PLC program sees of the vision box each scan, and what it sends
// back, in SI units and independent of the fieldbus. The fieldbus master
// (fieldbus.hpp) fills VisionInput from the one-request read of the input
// block and turns PlcOutputs into holding-register writes; unit tests script
// VisionInput directly.
#include "tdh/sim/world.hpp"

#include <cmath>
#include <cstdint>

namespace tdh::sim::plc {

// Commands of the contract's command word (config/register_map.yaml enum Command).
enum class VisionCommand : std::uint8_t {
  none,
  calib_start,
  calib_done,
  calib_accept,
  calib_reject,
  calib_abort,
  confirm_cameras,
  calib_reference,
};
const char* to_string(VisionCommand c);

// Acknowledgement state of the last command (enum CommandState).
enum class CommandState : std::uint8_t { idle, executing, completed, failed, refused, unknown };
const char* to_string(CommandState s);

struct VisionInput {
  bool link_ok = false;       // the read of this scan succeeded (and decoded)
  bool online = false;
  bool results_valid = false;
  bool target_in_reach = false;
  bool calibrated = false;
  bool calibrating = false;
  bool calibration_done = false;
  bool calibration_failed = false;
  bool fault = false;
  bool plc_link_ok = false;   // the box sees our heartbeat (it takes commands only then)
  std::uint32_t result_counter = 0;
  std::uint32_t vision_heartbeat = 0;
  // Set-points: valid only when all three decoded valid (not the invalid
  // code, inside the contract range, finite) and inside the robot's joint
  // limits. A malformed value is never obeyed.
  bool setpoint_valid = false;
  Joints setpoint;
  bool grab_valid = false;
  Vec3 grab_point_m{0, 0, 0};
  std::uint16_t cmd_ack_seq = 0;
  VisionCommand cmd_ack_command = VisionCommand::none;
  CommandState cmd_state = CommandState::unknown;
  std::uint16_t fault_code = 0;  // for the log when a command fails
  bool accuracy_valid = false;
  std::uint32_t accuracy_points = 0;
  double accuracy_rms_m = 0.0;
  double accuracy_max_m = 0.0;
  double accuracy_mae_m = 0.0;
  // CALIB_REFERENCE: the last taught pose the box recorded (-1: not published).
  int reference_pose_recorded = -1;
  std::uint16_t camera_model = 0, arm_model = 0;  // the active model's (0 when not published)
};

struct PlcOutputs {
  std::uint16_t plc_heartbeat = 0;
  Joints encoder;
  std::uint32_t encoder_counter = 0;
  double encoder_time_s = 0.0;
  VisionCommand command = VisionCommand::none;
  std::uint16_t command_seq = 0;
  double gripper_height_m = 0.0;
  // CALIB_REFERENCE: the taught pose the LED tool is held at, 0 while moving
  // (holding reference_pose; written apart from the block, on change).
  std::uint16_t reference_pose = 0;
  // The job's pipe size (holding pipe_diameter), written when it changes;
  // NaN: the PLC does not set it (the box uses its detect.pipe.diameter_m).
  double pipe_diameter_m = NAN;
};

}  // namespace tdh::sim::plc
