#include "tdh/sim/plc/contract_io.hpp"

#include "tdh/config/config_error.hpp"
#include "tdh/plc/codec.hpp"
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/names.hpp"

#include <cmath>

namespace tdh::sim::plc {

namespace names = tdh::plc::names;
using tdh::plc::Entry;

ContractCodec::ContractCodec(std::shared_ptr<const tdh::plc::RegisterMap> map, vision::JointLimits limits)
    : map_(std::move(map)), limits_(limits) {
  for (auto n : {names::status, names::result_counter, names::vision_heartbeat, names::setpoint_theta1,
                 names::setpoint_d2, names::setpoint_theta3, names::grab_x, names::grab_y, names::grab_z,
                 names::cmd_ack_seq, names::cmd_ack_command, names::cmd_state, names::fault_code, names::accuracy_points,
                 names::accuracy_rms, names::accuracy_max, names::accuracy_mae, names::plc_heartbeat, names::command,
                 names::command_seq, names::command_param, names::encoder_theta1, names::encoder_d2,
                 names::encoder_theta3, names::encoder_counter}) {
    need(n);
  }
  // The writable registers from 0 on, written in one FC16 (read-only ones
  // such as the map version after them are left alone).
  for (const auto id : map_->block_entries(tdh::plc::Block::holding)) {
    const Entry& e = map_->entry(id);
    if (!e.writable()) break;
    if (e.address != holding_write_size_) {
      throw config::ConfigError(map_->source(), e.name, "the PLC's holding registers must be contiguous from 0");
    }
    holding_write_size_ = static_cast<std::uint16_t>(e.address + e.word_count());
  }
}

const Entry& ContractCodec::need(std::string_view name) const {
  const Entry* e = map_->find(name);
  if (!e) throw config::ConfigError(map_->source(), std::string(name), "the soft PLC needs this register map entry");
  return *e;
}

namespace {
tdh::plc::Decoded get(const Entry& e, std::span<const std::uint16_t> block) {
  if (e.address + e.word_count() > block.size()) return {std::nan(""), 0, tdh::plc::CodecStatus::wrong_size};
  return tdh::plc::decode(e, block.subspan(e.address, e.word_count()));
}

VisionCommand to_vision_command(std::uint32_t code) {
  switch (static_cast<tdh::plc::Command>(code)) {
    case tdh::plc::Command::calib_start: return VisionCommand::calib_start;
    case tdh::plc::Command::calib_done: return VisionCommand::calib_done;
    case tdh::plc::Command::calib_accept: return VisionCommand::calib_accept;
    case tdh::plc::Command::calib_reject: return VisionCommand::calib_reject;
    case tdh::plc::Command::calib_abort: return VisionCommand::calib_abort;
    case tdh::plc::Command::confirm_cameras: return VisionCommand::confirm_cameras;
    case tdh::plc::Command::calib_reference: return VisionCommand::calib_reference;
    default: return VisionCommand::none;
  }
}


CommandState to_state(const tdh::plc::Decoded& d) {
  if (!d.valid()) return CommandState::unknown;
  switch (static_cast<tdh::plc::CommandState>(d.code)) {
    case tdh::plc::CommandState::idle: return CommandState::idle;
    case tdh::plc::CommandState::executing: return CommandState::executing;
    case tdh::plc::CommandState::completed: return CommandState::completed;
    case tdh::plc::CommandState::failed: return CommandState::failed;
    case tdh::plc::CommandState::refused: return CommandState::refused;
  }
  return CommandState::unknown;
}

// A set-point exactly at a joint limit may decode a rounding step beyond it.
bool within(double v, double lo, double hi) {
  constexpr double kEps = 1e-6;
  return std::isfinite(v) && v >= lo - kEps && v <= hi + kEps;
}
}  // namespace

tdh::plc::Command to_contract(VisionCommand c) {
  switch (c) {
    case VisionCommand::none: return tdh::plc::Command::none;
    case VisionCommand::calib_start: return tdh::plc::Command::calib_start;
    case VisionCommand::calib_done: return tdh::plc::Command::calib_done;
    case VisionCommand::calib_accept: return tdh::plc::Command::calib_accept;
    case VisionCommand::calib_reject: return tdh::plc::Command::calib_reject;
    case VisionCommand::calib_abort: return tdh::plc::Command::calib_abort;
    case VisionCommand::confirm_cameras: return tdh::plc::Command::confirm_cameras;
    case VisionCommand::calib_reference: return tdh::plc::Command::calib_reference;
  }
  return tdh::plc::Command::none;
}

VisionInput ContractCodec::decode_input(std::span<const std::uint16_t> block) const {
  VisionInput in;
  if (block.size() < map_->input_size()) return in;
  in.link_ok = true;
  const Entry& st = need(names::status);
  const auto status = get(st, block);
  auto bit = [&](std::string_view b) {
    const auto i = st.bit_index(b);
    return status.valid() && i && ((status.code >> *i) & 1u) != 0;
  };
  in.online = bit(names::bit_online);
  in.results_valid = bit(names::bit_results_valid);
  in.target_in_reach = bit(names::bit_target_in_reach);
  in.calibrated = bit(names::bit_calibrated);
  in.calibrating = bit(names::bit_calibrating);
  in.calibration_done = bit(names::bit_calibration_done);
  in.calibration_failed = bit(names::bit_calibration_failed);
  in.fault = bit(names::bit_fault);
  in.plc_link_ok = bit(names::bit_plc_link_ok);
  in.result_counter = get(need(names::result_counter), block).code;
  in.vision_heartbeat = get(need(names::vision_heartbeat), block).code;

  const auto t1 = get(need(names::setpoint_theta1), block);
  const auto d2 = get(need(names::setpoint_d2), block);
  const auto t3 = get(need(names::setpoint_theta3), block);
  in.setpoint = {t1.value, d2.value, t3.value};
  in.setpoint_valid = t1.valid() && d2.valid() && t3.valid() &&
                      within(t1.value, limits_.theta1_min_rad, limits_.theta1_max_rad) &&
                      within(d2.value, limits_.d2_min_m, limits_.d2_max_m) &&
                      within(t3.value, limits_.theta3_min_rad, limits_.theta3_max_rad);
  const auto gx = get(need(names::grab_x), block);
  const auto gy = get(need(names::grab_y), block);
  const auto gz = get(need(names::grab_z), block);
  in.grab_valid = gx.valid() && gy.valid() && gz.valid();
  in.grab_point_m = {gx.value, gy.value, gz.value};

  const auto seq = get(need(names::cmd_ack_seq), block);
  in.cmd_ack_seq = static_cast<std::uint16_t>(seq.code);
  const auto cmd = get(need(names::cmd_ack_command), block);
  in.cmd_ack_command = cmd.valid() ? to_vision_command(cmd.code) : VisionCommand::none;
  in.cmd_state = to_state(get(need(names::cmd_state), block));
  in.fault_code = static_cast<std::uint16_t>(get(need(names::fault_code), block).code);

  const auto pts = get(need(names::accuracy_points), block);
  const auto rms = get(need(names::accuracy_rms), block);
  const auto mx = get(need(names::accuracy_max), block);
  const auto mae = get(need(names::accuracy_mae), block);
  in.accuracy_valid = pts.valid() && rms.valid() && mx.valid() && pts.value > 0;
  in.accuracy_points = pts.valid() ? static_cast<std::uint32_t>(pts.value) : 0;
  in.accuracy_rms_m = rms.value;
  in.accuracy_max_m = mx.value;
  in.accuracy_mae_m = mae.value;
  if (const Entry* e = map_->find(names::reference_pose_recorded); e && e->address + e->word_count() <= block.size()) {
    const auto r = get(*e, block);
    in.reference_pose_recorded = r.valid() ? static_cast<int>(r.value) : -1;
  }
  if (const Entry* e = map_->find(names::camera_model); e && e->address < block.size())
    in.camera_model = static_cast<std::uint16_t>(get(*e, block).code);
  if (const Entry* e = map_->find(names::arm_model); e && e->address < block.size())
    in.arm_model = static_cast<std::uint16_t>(get(*e, block).code);
  return in;
}

std::optional<std::pair<std::uint16_t, std::vector<std::uint16_t>>> ContractCodec::encode_reference_pose(
    const PlcOutputs& out) const {
  const Entry* e = map_->find(names::reference_pose);
  if (!e || !e->writable()) return std::nullopt;
  const auto enc = tdh::plc::encode(*e, out.reference_pose);
  return std::pair{static_cast<std::uint16_t>(e->address),
                   std::vector<std::uint16_t>(enc.words.begin(), enc.words.begin() + e->word_count())};
}

std::vector<std::uint16_t> ContractCodec::encode_holding(const PlcOutputs& out) const {
  std::vector<std::uint16_t> words(holding_write_size_, 0);
  auto put = [&](std::string_view name, double v) {
    const Entry* e = map_->find(name);
    if (!e || !e->writable() || e->address + e->word_count() > holding_write_size_) return;
    const auto enc = tdh::plc::encode(*e, v);
    for (unsigned i = 0; i < e->word_count(); ++i) words[e->address + i] = enc.words[i];
  };
  // Writable entries the PLC does not know get their documented initial value.
  for (const auto id : map_->block_entries(tdh::plc::Block::holding)) {
    const Entry& e = map_->entry(id);
    if (!e.writable() || e.address + e.word_count() > holding_write_size_) continue;
    const auto enc = e.initial ? tdh::plc::encode(e, *e.initial) : tdh::plc::encode_invalid(e);
    for (unsigned i = 0; i < e.word_count(); ++i) words[e.address + i] = enc.words[i];
  }
  put(names::plc_heartbeat, out.plc_heartbeat);
  put(names::command, static_cast<double>(static_cast<std::uint16_t>(to_contract(out.command))));
  put(names::command_seq, out.command_seq);
  put(names::command_param, 0.0);
  put(names::encoder_theta1, out.encoder.theta1_rad);
  put(names::encoder_d2, out.encoder.d2_m);
  put(names::encoder_theta3, out.encoder.theta3_rad);
  put(names::encoder_counter, static_cast<double>(out.encoder_counter % 65536u));
  // The PLC clock of the sample, in the entry's range (it wraps like a PLC's ms timer).
  if (const Entry* e = map_->find(names::encoder_time)) {
    const double span = e->max - e->min;
    put(names::encoder_time, span > 0.0 ? std::fmod(std::max(out.encoder_time_s, 0.0), span) : 0.0);
  }
  put(names::gripper_height, out.gripper_height_m);
  return words;
}

std::optional<std::pair<std::uint16_t, std::vector<std::uint16_t>>> ContractCodec::encode_pipe_diameter(double m) const {
  const Entry* e = map_->find(names::pipe_diameter);
  if (!e || e->block != tdh::plc::Block::holding || !e->writable()) return std::nullopt;
  const auto enc = tdh::plc::encode(*e, m);
  return std::make_pair(e->address, std::vector<std::uint16_t>(enc.words.begin(), enc.words.begin() + e->word_count()));
}

}  // namespace tdh::sim::plc
