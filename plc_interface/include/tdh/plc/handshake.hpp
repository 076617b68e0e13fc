#pragma once
// The handshake between the box and the PLC, in the spirit of industrial
// vision sensors (docs/register_map.md, "Handshake", is the PLC's view):
//  - result_counter increments with every published result: new result = counter changed;
//  - results_valid is set with a valid result and cleared when the result is
//    older than results_max_age_s (or the publisher says it is not valid);
//  - plc_link_ok: the PLC heartbeat register changed within plc_heartbeat_timeout_s;
//  - commands: the PLC writes command + command_param, then a new command_seq
//    (or all three in one FC16). The box takes a command when command_seq
//    differs from the last one seen while the link is ok; the first value seen
//    when the link comes up is only a baseline (a stale command in the PLC's
//    registers is never replayed after a box restart). It acknowledges with
//    cmd_ack_seq = command_seq, cmd_ack_command, and cmd_state
//    executing / completed / failed / refused, with cmd_error saying why.
//
// Pure: time comes in as an argument (seconds on the box's steady clock),
// the register image is only touched through snapshots and InputUpdate.
#include "tdh/plc/register_image.hpp"

#include <cstdint>
#include <optional>
#include <string_view>

namespace tdh::config {
class YamlReader;
}

namespace tdh::plc {

// Values of the `command` holding register (enum in the map).
enum class Command : std::uint16_t {
  none = 0,
  calib_start = 1,    // start collecting calibration samples (param: minimum samples, 0 = configured)
  calib_done = 2,     // the sweep is finished: solve, refine, run the accuracy test
  calib_accept = 3,   // make the new model active (and save it)
  calib_reject = 4,   // discard the new model, keep the active one
  calib_abort = 5,    // stop collecting or solving, keep the active model
  reset_faults = 6,   // clear latched faults
  // Record the surveyed reference poses and re-solve the last sweep with
  // the arm error they measure (param: poses to visit, 0 = the survey's).
  calib_reference = 7,
  // The cameras now fitted replace the calibrated pair: the operator says
  // they are mounted as the old ones were (same pose and lenses), and the
  // model is kept for them (its camera serials rewritten).
  confirm_cameras = 8,
};
// A command word this build knows (the codes need not be contiguous).
bool known_command(std::uint16_t code);
std::string_view to_string(Command c);

enum class CommandState : std::uint16_t { idle = 0, executing = 1, completed = 2, failed = 3, refused = 4 };
std::string_view to_string(CommandState s);

enum class CommandError : std::uint16_t {
  none = 0,
  unknown_command = 1,
  parameter_out_of_range = 2,
  not_allowed_now = 3,   // e.g. CALIB_ACCEPT with no calibration awaiting a decision
  busy = 4,              // another command is executing
  execution_failed = 5,  // see fault_code / calib_phase
  aborted = 6,
};
std::string_view to_string(CommandError e);

enum class FaultCode : std::uint16_t {
  none = 0,
  camera_left_lost = 1,
  camera_right_lost = 2,
  cameras_lost = 3,
  no_calibration = 4,
  model_file_error = 5,
  plc_link_lost = 6,
  encoder_stale = 7,
  processing_overrun = 8,
  calibration_failed = 9,
  internal_error = 10,
  model_degraded = 11,
  // The cameras delivering images are not the pair the model was calibrated
  // with (their serial numbers differ): no results until recalibrated or
  // CONFIRM_CAMERAS.
  camera_pair_changed = 12,
  // The last CALIB_REFERENCE was refused (too few or non-constraining
  // poses, a survey that disagrees with the images).
  reference_refused = 13,
};

enum class CalibPhase : std::uint16_t {
  idle = 0,
  collecting = 1,
  solving = 2,
  testing = 3,
  awaiting_decision = 4,
  accepted = 5,
  rejected = 6,
  failed = 7,
  aborted = 8,
};

struct HandshakeConfig {
  double results_max_age_s = 0.5;
  double plc_heartbeat_timeout_s = 1.0;
  double vision_heartbeat_period_s = 0.1;
  // CALIB_START's parameter: 0 (use the configured count) or within this range.
  std::int32_t calib_min_samples = 20;
  std::int32_t calib_max_samples = 100000;
};
// Reads the `handshake` section of config/vision.yaml (all keys optional).
HandshakeConfig load_handshake_config(const config::YamlReader& section);

struct CommandRequest {
  Command command = Command::none;
  std::uint16_t seq = 0;
  std::int32_t param = 0;
};

class Handshake {
 public:
  explicit Handshake(HandshakeConfig cfg = {}) : cfg_(cfg) {}

  // Call once per service tick with the latest holding snapshot. Updates the
  // heartbeat watchdog and returns a new, valid command for the application
  // to run. An unknown command or a bad parameter is refused here (state
  // refused, error set) and not returned.
  std::optional<CommandRequest> on_holding(const BlockSnapshot& holding, double now_s);

  // A new result was published (valid: the publisher's verdict: pipe found,
  // model ok). capture_time_s is the frame's capture time.
  void on_result(bool valid, double capture_time_s, double now_s);

  // Acknowledgements of the command with sequence `seq` (ignored if it is not
  // the current one: a newer command superseded it).
  void executing(std::uint16_t seq);
  void completed(std::uint16_t seq);
  void failed(std::uint16_t seq, CommandError why);
  void refuse(std::uint16_t seq, CommandError why);

  bool plc_link_ok(double now_s) const;
  bool results_valid(double now_s) const;
  std::uint16_t result_counter() const { return result_counter_; }
  std::uint16_t plc_heartbeat() const { return last_heartbeat_; }
  std::uint32_t heartbeats_seen() const { return heartbeats_seen_; }
  const CommandRequest& current_command() const { return current_; }
  CommandState command_state() const { return state_; }
  CommandError command_error() const { return error_; }

  // Writes the handshake's registers: status bits results_valid and
  // plc_link_ok, result_counter, vision_heartbeat, data_age, the command
  // acknowledge and plc_heartbeat_echo. Everything else belongs to the publisher.
  void write(InputUpdate& u, double now_s) const;

  const HandshakeConfig& config() const { return cfg_; }

 private:
  HandshakeConfig cfg_;
  // heartbeat watchdog
  bool heartbeat_seen_ = false;
  std::uint16_t last_heartbeat_ = 0;
  double last_heartbeat_change_s_ = 0.0;
  std::uint32_t heartbeats_seen_ = 0;
  bool link_was_ok_ = false;
  // commands
  bool seq_baseline_ = false;
  std::uint16_t last_seq_ = 0;
  CommandRequest current_{};
  bool have_command_ = false;
  CommandState state_ = CommandState::idle;
  CommandError error_ = CommandError::none;
  // results
  std::uint16_t result_counter_ = 0;
  bool result_valid_ = false;
  bool have_result_ = false;
  double last_result_s_ = 0.0;
  double last_capture_s_ = 0.0;
};

}  // namespace tdh::plc
