#include "tdh/plc/handshake.hpp"

#include "tdh/config/yaml_reader.hpp"
#include "tdh/plc/names.hpp"

#include <cmath>

namespace tdh::plc {

std::string_view to_string(Command c) {
  switch (c) {
    case Command::none: return "NONE";
    case Command::calib_start: return "CALIB_START";
    case Command::calib_done: return "CALIB_DONE";
    case Command::calib_accept: return "CALIB_ACCEPT";
    case Command::calib_reject: return "CALIB_REJECT";
    case Command::calib_abort: return "CALIB_ABORT";
    case Command::reset_faults: return "RESET_FAULTS";
    case Command::calib_reference: return "CALIB_REFERENCE";
    case Command::confirm_cameras: return "CONFIRM_CAMERAS";
  }
  return "?";
}

bool known_command(std::uint16_t code) {
  switch (static_cast<Command>(code)) {
    case Command::none:
    case Command::calib_start:
    case Command::calib_done:
    case Command::calib_accept:
    case Command::calib_reject:
    case Command::calib_abort:
    case Command::reset_faults:
    case Command::calib_reference:
    case Command::confirm_cameras: return true;
  }
  return false;
}

std::string_view to_string(CommandState s) {
  switch (s) {
    case CommandState::idle: return "IDLE";
    case CommandState::executing: return "EXECUTING";
    case CommandState::completed: return "COMPLETED";
    case CommandState::failed: return "FAILED";
    case CommandState::refused: return "REFUSED";
  }
  return "?";
}

std::string_view to_string(CommandError e) {
  switch (e) {
    case CommandError::none: return "NONE";
    case CommandError::unknown_command: return "UNKNOWN_COMMAND";
    case CommandError::parameter_out_of_range: return "PARAMETER_OUT_OF_RANGE";
    case CommandError::not_allowed_now: return "NOT_ALLOWED_NOW";
    case CommandError::busy: return "BUSY";
    case CommandError::execution_failed: return "EXECUTION_FAILED";
    case CommandError::aborted: return "ABORTED";
  }
  return "?";
}

HandshakeConfig load_handshake_config(const config::YamlReader& s) {
  s.reject_unknown_keys({"results_max_age_s", "plc_heartbeat_timeout_s", "vision_heartbeat_period_s",
                         "calib_min_samples", "calib_max_samples"});
  HandshakeConfig c;
  c.results_max_age_s = s.get_or<double>("results_max_age_s", c.results_max_age_s, {.min = 0.01, .max = 3600});
  c.plc_heartbeat_timeout_s =
      s.get_or<double>("plc_heartbeat_timeout_s", c.plc_heartbeat_timeout_s, {.min = 0.05, .max = 3600});
  c.vision_heartbeat_period_s =
      s.get_or<double>("vision_heartbeat_period_s", c.vision_heartbeat_period_s, {.min = 0.005, .max = 60});
  c.calib_min_samples = s.get_or<int>("calib_min_samples", c.calib_min_samples, {.min = 1, .max = 1000000});
  c.calib_max_samples = s.get_or<int>("calib_max_samples", c.calib_max_samples, {.min = 1, .max = 1000000});
  if (c.calib_max_samples < c.calib_min_samples) s.fail("calib_max_samples", "must be >= calib_min_samples");
  return c;
}

std::optional<CommandRequest> Handshake::on_holding(const BlockSnapshot& holding, double now_s) {
  // Heartbeat watchdog: any change of the register counts as a beat.
  Decoded hb = holding.get(names::plc_heartbeat);
  if (hb.valid()) {
    auto v = static_cast<std::uint16_t>(hb.code);
    if (!heartbeat_seen_ || v != last_heartbeat_) {
      if (heartbeat_seen_ || v != 0) {
        last_heartbeat_change_s_ = now_s;
        ++heartbeats_seen_;
        heartbeat_seen_ = true;
      }
      last_heartbeat_ = v;
    }
  }
  const bool link = plc_link_ok(now_s);
  Decoded seq = holding.get(names::command_seq);
  if (!link) {
    // A new baseline is taken when the link comes (back) up.
    link_was_ok_ = false;
    seq_baseline_ = false;
    return std::nullopt;
  }
  if (!seq.valid()) return std::nullopt;
  auto s = static_cast<std::uint16_t>(seq.code);
  if (!link_was_ok_ || !seq_baseline_) {
    link_was_ok_ = true;
    seq_baseline_ = true;
    last_seq_ = s;
    return std::nullopt;
  }
  if (s == last_seq_) return std::nullopt;
  last_seq_ = s;

  CommandRequest req;
  req.seq = s;
  Decoded cmd = holding.get(names::command);
  Decoded param = holding.get(names::command_param);
  req.param = param.valid() ? static_cast<std::int32_t>(param.value) : 0;
  current_ = req;
  have_command_ = true;
  if (!cmd.valid() || !known_command(static_cast<std::uint16_t>(cmd.code))) {
    current_.command = Command::none;
    refuse(s, CommandError::unknown_command);
    return std::nullopt;
  }
  req.command = static_cast<Command>(cmd.code);
  current_.command = req.command;
  if (!param.valid()) {
    refuse(s, CommandError::parameter_out_of_range);
    return std::nullopt;
  }
  bool param_ok = true;
  if (req.command == Command::calib_start) {
    param_ok = req.param == 0 || (req.param >= cfg_.calib_min_samples && req.param <= cfg_.calib_max_samples);
  } else if (req.command == Command::calib_reference) {
    // The poses to visit (the box refuses more than its survey file has).
    param_ok = req.param >= 0 && req.param <= 1000;
  } else {
    param_ok = req.param == 0;
  }
  if (!param_ok) {
    refuse(s, CommandError::parameter_out_of_range);
    return std::nullopt;
  }
  if (req.command == Command::none) {
    // NONE with a new sequence number is a no-op that completes at once (lets
    // a PLC test the acknowledge path).
    completed(s);
    return std::nullopt;
  }
  state_ = CommandState::idle;
  error_ = CommandError::none;
  return req;
}

void Handshake::on_result(bool valid, double capture_time_s, double now_s) {
  ++result_counter_;
  have_result_ = true;
  result_valid_ = valid;
  last_result_s_ = now_s;
  last_capture_s_ = capture_time_s;
}

void Handshake::executing(std::uint16_t seq) {
  if (!have_command_ || seq != current_.seq) return;
  state_ = CommandState::executing;
  error_ = CommandError::none;
}

void Handshake::completed(std::uint16_t seq) {
  if (!have_command_ || seq != current_.seq) return;
  state_ = CommandState::completed;
  error_ = CommandError::none;
}

void Handshake::failed(std::uint16_t seq, CommandError why) {
  if (!have_command_ || seq != current_.seq) return;
  state_ = CommandState::failed;
  error_ = why;
}

void Handshake::refuse(std::uint16_t seq, CommandError why) {
  if (!have_command_ || seq != current_.seq) return;
  state_ = CommandState::refused;
  error_ = why;
}

bool Handshake::plc_link_ok(double now_s) const {
  return heartbeat_seen_ && (now_s - last_heartbeat_change_s_) <= cfg_.plc_heartbeat_timeout_s;
}

bool Handshake::results_valid(double now_s) const {
  return have_result_ && result_valid_ && (now_s - last_capture_s_) <= cfg_.results_max_age_s;
}

void Handshake::write(InputUpdate& u, double now_s) const {
  u.set_bit(names::status, names::bit_results_valid, results_valid(now_s));
  u.set_bit(names::status, names::bit_plc_link_ok, plc_link_ok(now_s));
  u.set(names::result_counter, result_counter_);
  const double beats = std::floor(now_s / cfg_.vision_heartbeat_period_s);
  u.set(names::vision_heartbeat, std::fmod(beats, 65536.0));
  if (have_result_) {
    u.set(names::data_age, now_s - last_capture_s_);
  } else {
    u.set_invalid(names::data_age);
  }
  u.set(names::plc_heartbeat_echo, last_heartbeat_);
  if (have_command_) {
    u.set(names::cmd_ack_seq, current_.seq);
    u.set(names::cmd_ack_command, static_cast<double>(current_.command));
    u.set(names::cmd_state, static_cast<double>(state_));
    u.set(names::cmd_error, static_cast<double>(error_));
  }
}

}  // namespace tdh::plc
