#include "tdh/sim/plc/can_contract_io.hpp"

#include "tdh/config/config_error.hpp"
#include "tdh/plc/codec.hpp"
#include "tdh/plc/names.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::sim::plc {

namespace names = tdh::plc::names;
using tdh::plc::CanDirection;
using tdh::plc::CanFrameDef;
using tdh::plc::CanPayload;
using tdh::plc::Entry;

namespace {
bool carries(const CanFrameDef& f, std::string_view entry) {
  for (const auto& s : f.signals) {
    if (s.name == entry) return true;
  }
  return false;
}

bool same(const CanPayload& a, const CanPayload& b) { return a.dlc == b.dlc && a.data == b.data; }
}  // namespace

CanVisionFrames::CanVisionFrames(std::shared_ptr<const tdh::plc::CanMap> can, std::shared_ptr<const ContractCodec> codec)
    : can_(std::move(can)), codec_(std::move(codec)) {
  std::optional<std::size_t> hb, st, sp;
  for (const CanFrameDef& f : can_->frames()) {
    if (f.direction != CanDirection::tx) continue;
    Slot s;
    s.def = &f;
    s.stale_after_s = kStalePeriods * f.period_s;
    for (std::size_t i = 0; i < f.signals.size(); ++i) {
      if (f.signals[i].name == names::result_counter) s.counter_signal = i;
    }
    const std::size_t idx = slots_.size();
    if (!hb && carries(f, names::vision_heartbeat)) hb = idx;
    if (!st && carries(f, names::status)) st = idx;
    if (!sp && carries(f, names::setpoint_theta1)) sp = idx;
    slots_.push_back(s);
  }
  auto need = [&](const std::optional<std::size_t>& i, const char* what) {
    if (!i) throw config::ConfigError(can_->source(), "can.frames", std::string("the soft PLC needs a tx frame with ") + what);
    if (slots_[*i].def->period_s <= 0.0) {
      throw config::ConfigError(can_->source(), "can.frames." + slots_[*i].def->name,
                                "the soft PLC judges this frame's age by its period: period_ms must be > 0");
    }
    return *i;
  };
  heartbeat_ = need(hb, "vision_heartbeat");
  status_ = need(st, "status");
  setpoint_ = need(sp, "setpoint_theta1");
  if (!slots_[setpoint_].counter_signal) {
    throw config::ConfigError(can_->source(), "can.frames." + slots_[setpoint_].def->name,
                              "the set-point frame must carry result_counter");
  }
  const auto& map = codec_->map();
  invalid_block_.assign(map.input_size(), 0);
  for (const auto id : map.block_entries(tdh::plc::Block::input)) {
    const Entry& e = map.entry(id);
    const auto enc = tdh::plc::encode_invalid(e);
    for (unsigned i = 0; i < e.word_count(); ++i) invalid_block_[e.address + i] = enc.words[i];
  }
}

bool CanVisionFrames::receive(std::uint32_t id, bool extended, const CanPayload& payload, double rx_time_s) {
  for (Slot& s : slots_) {
    if (s.def->id != id || s.def->extended != extended) continue;
    if (payload.dlc < s.def->dlc) return false;
    s.have = true;
    s.rx_time_s = rx_time_s;
    s.payload = payload;
    return true;
  }
  return false;
}

const CanVisionFrames::Slot* CanVisionFrames::slot(std::string_view frame_name) const {
  for (const Slot& s : slots_) {
    if (s.def->name == frame_name) return &s;
  }
  return nullptr;
}

bool CanVisionFrames::slot_fresh(const Slot& s, double t_s) const {
  // A frame time-stamped a little after t_s (kernel time vs the scan's clock read) is fresh.
  return s.have && t_s - s.rx_time_s <= s.stale_after_s;
}

std::optional<double> CanVisionFrames::age_s(std::string_view frame_name, double t_s) const {
  const Slot* s = slot(frame_name);
  if (!s || !s->have) return std::nullopt;
  return t_s - s->rx_time_s;
}

bool CanVisionFrames::fresh(std::string_view frame_name, double t_s) const {
  const Slot* s = slot(frame_name);
  return s && slot_fresh(*s, t_s);
}

VisionInput CanVisionFrames::decode(double t_s) const {
  std::vector<std::uint16_t> block = invalid_block_;
  const Slot& sp = slots_[setpoint_];
  const bool sp_fresh = slot_fresh(sp, t_s);
  const std::uint64_t counter =
      sp_fresh ? tdh::plc::extract_raw(sp.def->signals[*sp.counter_signal], sp.payload.data) : 0;

  for (std::size_t k = 0; k < slots_.size(); ++k) {
    const Slot& s = slots_[k];
    if (!slot_fresh(s, t_s)) continue;
    if (s.counter_signal && k != setpoint_) {
      // Another result than the set-point's (or no set-point at all): not this snapshot's.
      const auto& cs = s.def->signals[*s.counter_signal];
      if (!sp_fresh || tdh::plc::extract_raw(cs, s.payload.data) != (counter & cs.value_mask)) continue;
    }
    const tdh::plc::DecodedFrame d = tdh::plc::decode_frame(*s.def, s.payload);
    for (std::size_t i = 0; i < d.count; ++i) {
      // The counter is the set-point frame's (the others carry only its low bits).
      if (s.counter_signal && i == *s.counter_signal && k != setpoint_) continue;
      if (!d.signals[i].valid()) continue;  // stays at the invalid code
      const Entry& e = *s.def->signals[i].register_entry;
      const auto enc = tdh::plc::encode(e, d.signals[i].value);
      for (unsigned w = 0; w < e.word_count(); ++w) block[e.address + w] = enc.words[w];
    }
  }
  VisionInput in = codec_->decode_input(block);
  in.link_ok = slot_fresh(slots_[heartbeat_], t_s) && slot_fresh(slots_[status_], t_s);
  return in;
}

CanPlcFrames::CanPlcFrames(std::shared_ptr<const tdh::plc::CanMap> can) : can_(std::move(can)) {
  for (const CanFrameDef& f : can_->frames()) {
    if (f.direction != CanDirection::rx) continue;
    Slot s;
    s.def = &f;
    slots_.push_back(s);
  }
}

CanPayload CanPlcFrames::encode(const CanFrameDef& f, const PlcOutputs& out, bool* complete) {
  CanPayload p;
  if (complete) *complete = true;
  p.dlc = f.dlc;
  for (const auto& s : f.signals) {
    const Entry& e = *s.register_entry;
    std::optional<double> v;
    if (s.name == names::plc_heartbeat) v = out.plc_heartbeat;
    else if (s.name == names::command) v = static_cast<double>(static_cast<std::uint16_t>(to_contract(out.command))) * e.scale;
    else if (s.name == names::command_seq) v = out.command_seq;
    else if (s.name == names::command_param) v = 0.0;
    else if (s.name == names::encoder_theta1) v = out.encoder.theta1_rad;
    else if (s.name == names::encoder_d2) v = out.encoder.d2_m;
    else if (s.name == names::encoder_theta3) v = out.encoder.theta3_rad;
    else if (s.name == names::encoder_counter) v = static_cast<double>(out.encoder_counter % 65536u);
    else if (s.name == names::gripper_height) v = out.gripper_height_m;
    else if (s.name == names::pipe_diameter && std::isfinite(out.pipe_diameter_m)) v = out.pipe_diameter_m;
    else if (s.name == names::reference_pose) v = out.reference_pose;
    else if (e.initial) v = *e.initial;  // an entry the PLC does not know: its documented initial value
    if (!v && complete) *complete = false;
    const std::uint64_t raw = v ? tdh::plc::encode_signal(s, *v).raw : s.invalid_raw.value_or(0);
    tdh::plc::insert_raw(s, raw, p.data);
  }
  return p;
}

void CanPlcFrames::due(double t_s, const PlcOutputs& out, std::vector<PlcFrame>* frames) {
  // A periodic frame goes out in the scan nearest to its due time, so scan
  // jitter neither skips nor doubles one (half the last scan interval early counts).
  const double half_scan_s = have_last_t_ ? std::max(0.0, 0.5 * (t_s - last_t_s_)) : 0.0;
  have_last_t_ = true;
  last_t_s_ = t_s;
  for (Slot& s : slots_) {
    // A frame with a value the PLC does not have yet (no job's pipe size) is
    // not sent: the box would refuse its invalid code. The Modbus side
    // likewise writes pipe_diameter only once known.
    bool complete = true;
    const CanPayload p = encode(*s.def, out, &complete);
    if (!complete) continue;
    // The pose frame belongs to the reference step: not sent before the PLC
    // first holds the tool at a pose (then on change, 0 included).
    const bool pose = std::any_of(s.def->signals.begin(), s.def->signals.end(),
                                  [](const auto& sg) { return sg.name == names::reference_pose; });
    if (pose && !s.started && out.reference_pose == 0) continue;
    const double period = s.def->period_s;
    bool send = false;
    if (period > 0.0) {
      send = !s.started || t_s + std::min(half_scan_s, 0.5 * period) >= s.next_due_s;
      if (send) {
        s.next_due_s = s.started ? s.next_due_s + period : t_s + period;
        if (s.next_due_s < t_s) s.next_due_s = t_s + period;  // after an overrun: no burst
      }
    } else {
      send = !s.started || !same(p, s.last) || t_s >= s.next_due_s;
      if (send) s.next_due_s = t_s + kOnChangeRefreshS;
    }
    if (!send) continue;
    s.started = true;
    s.last = p;
    frames->push_back({s.def, p});
  }
}

}  // namespace tdh::sim::plc
