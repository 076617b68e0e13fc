#include "tdh/sim/plc/truth_log.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace tdh::sim::plc {

namespace {
constexpr const char* kColumns[] = {
    "t_s",           "program",        "state",          "link_ok",          "gate_usable",      "gate_reason",
    "motion",        "true_theta1_rad", "true_d2_m",     "true_theta3_rad",  "enc_theta1_rad",   "enc_d2_m",
    "enc_theta3_rad", "enc_counter",   "enc_sample_t_s", "sp_valid",         "sp_theta1_rad",    "sp_d2_m",
    "sp_theta3_rad", "result_counter", "vision_heartbeat", "followed",       "true_gripper_x_m", "true_gripper_y_m",
    "true_gripper_z_m", "pipe_id",     "pipe_grab_x_m",  "pipe_grab_y_m",    "pipe_grab_z_m",    "joint_speed",
    "events"};

std::string num(double v) {
  if (!std::isfinite(v)) return "nan";
  return fmt::format("{:.7g}", v);
}
}  // namespace

TruthLog::TruthLog(const std::string& path) {
  if (path.ends_with(".jsonl")) {
    json_ = true;
  } else if (!path.ends_with(".csv")) {
    throw std::runtime_error("truth log '" + path + "': the file name must end in .csv or .jsonl");
  }
  f_ = std::fopen(path.c_str(), "w");
  if (!f_) throw std::runtime_error("truth log '" + path + "': cannot create the file");
  if (!json_) {
    std::string h;
    for (const char* c : kColumns) h += std::string(h.empty() ? "" : ",") + c;
    std::fprintf(f_, "%s\n", h.c_str());
  }
}

TruthLog::~TruthLog() {
  if (f_) std::fclose(f_);
}

void TruthLog::flush() {
  if (f_) std::fflush(f_);
}

void TruthLog::write(const SoftPlc& plc, const WorldState& truth, const std::vector<std::string>& injected) {
  const ScanRecord& r = plc.last();
  const auto& c = r.ctx;
  const Joints v = plc.plant().motion().velocity();
  const double speed = std::sqrt(v.theta1_rad * v.theta1_rad + v.d2_m * v.d2_m + v.theta3_rad * v.theta3_rad);
  std::string events;
  for (const auto& e : r.events) events += (events.empty() ? "" : ";") + e;
  for (const auto& e : injected) events += (events.empty() ? "" : ";") + e;
  const bool have_pipe = !truth.pipes.empty();
  const Vec3 gp = have_pipe ? truth.pipes.front().grab_point_m : Vec3(NAN, NAN, NAN);
  const std::string vals[] = {
      fmt::format("{:.6f}", r.t_s),
      plc.program().name(),
      plc.program().state_name(),
      c.vision.link_ok ? "1" : "0",
      c.gate.usable ? "1" : "0",
      to_string(c.gate.reason),
      to_string(r.motion_mode),
      num(truth.true_joints.theta1_rad),
      num(truth.true_joints.d2_m),
      num(truth.true_joints.theta3_rad),
      num(c.encoders.joints.theta1_rad),
      num(c.encoders.joints.d2_m),
      num(c.encoders.joints.theta3_rad),
      std::to_string(c.encoders.counter),
      fmt::format("{:.6f}", c.encoders.sample_time_s),
      c.vision.setpoint_valid ? "1" : "0",
      num(c.vision.setpoint.theta1_rad),
      num(c.vision.setpoint.d2_m),
      num(c.vision.setpoint.theta3_rad),
      std::to_string(c.vision.result_counter),
      std::to_string(c.vision.vision_heartbeat),
      r.moving_on_vision ? "1" : "0",
      num(truth.true_gripper_p0.x()),
      num(truth.true_gripper_p0.y()),
      num(truth.true_gripper_p0.z()),
      std::to_string(have_pipe ? truth.pipes.front().id : 0),
      num(gp.x()),
      num(gp.y()),
      num(gp.z()),
      num(speed),
      events};
  constexpr std::size_t n = sizeof(kColumns) / sizeof(kColumns[0]);
  static_assert(n == sizeof(vals) / sizeof(vals[0]));
  std::string line;
  if (json_) {
    line = "{";
    for (std::size_t i = 0; i < n; ++i) {
      const bool text = i == 1 || i == 2 || i == 5 || i == 6 || i == n - 1;
      const bool nan = vals[i] == "nan";
      line += fmt::format("{}\"{}\":{}", i ? "," : "", kColumns[i],
                          nan ? "null" : text ? "\"" + vals[i] + "\"" : vals[i]);
    }
    line += "}";
  } else {
    for (std::size_t i = 0; i < n; ++i) line += (i ? "," : "") + vals[i];
  }
  std::fprintf(f_, "%s\n", line.c_str());
}

}  // namespace tdh::sim::plc
