#include "tdh/sim/scenario_plc.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <cmath>

namespace tdh::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;

Joints read_pose(const config::YamlReader& r, Joints def) {
  r.reject_unknown_keys({"theta1_deg", "d2_m", "theta3_deg"});
  def.theta1_rad = r.get_or<double>("theta1_deg", def.theta1_rad / kDeg, {-180, 180}) * kDeg;
  def.d2_m = r.get_or<double>("d2_m", def.d2_m, {0.0, 5.0});
  def.theta3_rad = r.get_or<double>("theta3_deg", def.theta3_rad / kDeg, {-360, 360}) * kDeg;
  return def;
}

bool within_limits(const vision::JointLimits& L, const Joints& q) {
  return q.theta1_rad >= L.theta1_min_rad && q.theta1_rad <= L.theta1_max_rad && q.d2_m >= L.d2_min_m &&
         q.d2_m <= L.d2_max_m && q.theta3_rad >= L.theta3_min_rad && q.theta3_rad <= L.theta3_max_rad;
}
}  // namespace

PlcSpec default_plc_spec(const World& world) {
  PlcSpec s;
  const auto& L = world.robot.geometry.limits;
  s.tripout.ready = {0.0, std::max(L.d2_min_m, 0.45), world.robot.theta3_grab_rad};
  // The fingerboard to the left of the well, beside the camera view.
  s.tripout.rack_slots_xy_m = {{-0.90, 1.90}, {-0.98, 1.90}, {-1.06, 1.90}, {-0.90, 2.00}, {-0.98, 2.00},
                               {-1.06, 2.00}, {-0.90, 2.10}, {-0.98, 2.10}, {-1.06, 2.10}};
  return s;
}

PlcSpec load_plc_spec(const std::string& scenario_file, const World& world) {
  using config::YamlReader;
  PlcSpec s = default_plc_spec(world);
  YamlReader root = YamlReader::load_file(scenario_file);
  if (auto p = root.optional_child("plc")) {
    p->reject_unknown_keys({"scan_period_s", "link", "encoders", "tripout", "calibration", "jog_speed_fraction"});
    s.scan_period_s = p->get_or<double>("scan_period_s", s.scan_period_s, {0.001, 0.5});
    if (auto l = p->optional_child("link")) {
      l->reject_unknown_keys(
          {"stale_scans", "heartbeat_timeout_s", "connect_timeout_s", "response_timeout_s", "link_lost_abort_s"});
      auto& k = s.link;
      k.stale_scans = l->get_or<int>("stale_scans", k.stale_scans, {1, 1000});
      k.heartbeat_timeout_s = l->get_or<double>("heartbeat_timeout_s", k.heartbeat_timeout_s, {0.005, 10.0});
      k.connect_timeout_s = l->get_or<double>("connect_timeout_s", k.connect_timeout_s, {0.01, 30.0});
      k.response_timeout_s = l->get_or<double>("response_timeout_s", k.response_timeout_s, {0.001, 5.0});
      k.link_lost_abort_s = l->get_or<double>("link_lost_abort_s", k.link_lost_abort_s, {0.01, 600.0});
    }
    if (auto e = p->optional_child("encoders")) {
      e->reject_unknown_keys({"latency_s", "noise_counts"});
      s.encoders.latency_s = e->get_or<double>("latency_s", s.encoders.latency_s, {0.0, 1.0});
      s.encoders.noise_counts = e->get_or<double>("noise_counts", s.encoders.noise_counts, {0.0, 100.0});
    }
    if (auto t = p->optional_child("tripout")) {
      t->reject_unknown_keys({"ready", "align_tolerance_deg", "approach_tolerance_m", "settle_scans",
                              "approach_max_relative_speed_m_s", "approach_timeout_s",
                              "grab_tolerance_m", "gripper_close_s", "gripper_open_s", "lift_s", "max_attempts",
                              "rack_slots", "present_delay_s"});
      auto& k = s.tripout;
      if (auto r = t->optional_child("ready")) k.ready = read_pose(*r, k.ready);
      k.align_tolerance_rad = t->get_or<double>("align_tolerance_deg", k.align_tolerance_rad / kDeg, {0.01, 45}) * kDeg;
      k.approach_tolerance_m = t->get_or<double>("approach_tolerance_m", k.approach_tolerance_m, {0.0005, 0.5});
      k.settle_scans = t->get_or<int>("settle_scans", k.settle_scans, {1, 1000});
      k.approach_max_relative_speed_m_s =
          t->get_or<double>("approach_max_relative_speed_m_s", k.approach_max_relative_speed_m_s, {0.0, 10.0});
      k.approach_timeout_s = t->get_or<double>("approach_timeout_s", k.approach_timeout_s, {0.0, 3600.0});
      k.grab_tolerance_m = t->get_or<double>("grab_tolerance_m", k.grab_tolerance_m, {0.001, 0.5});
      k.gripper_close_s = t->get_or<double>("gripper_close_s", k.gripper_close_s, {0.0, 10.0});
      k.gripper_open_s = t->get_or<double>("gripper_open_s", k.gripper_open_s, {0.0, 10.0});
      k.lift_s = t->get_or<double>("lift_s", k.lift_s, {0.0, 30.0});
      k.max_attempts = t->get_or<int>("max_attempts", k.max_attempts, {1, 100});
      k.present_delay_s = t->get_or<double>("present_delay_s", k.present_delay_s, {0.0, 60.0});
      if (t->has("rack_slots")) {
        k.rack_slots_xy_m.clear();
        for (const auto& e : t->sequence("rack_slots")) {
          e.reject_unknown_keys({"x_m", "y_m"});
          k.rack_slots_xy_m.emplace_back(e.get<double>("x_m", {-5, 5}), e.get<double>("y_m", {-5, 5}));
          const auto ik = vision::inverse(world.robot.geometry, k.rack_slots_xy_m.back(), world.robot.theta3_grab_rad);
          if (!ik.ok()) e.fail("", std::string("rack slot is not reachable by the robot: ") + vision::to_string(ik.status));
        }
        if (k.rack_slots_xy_m.empty()) t->fail("rack_slots", "expected at least one rack slot");
      }
      if (!within_limits(world.robot.geometry.limits, k.ready)) t->fail("ready", "ready pose outside the joint limits");
    }
    if (auto c = p->optional_child("calibration")) {
      c->reject_unknown_keys({"rows", "row_speed_fraction", "mount_s", "ack_timeout_s", "result_timeout_s",
                              "accept_max_rms_mm", "accept_max_error_mm"});
      auto& k = s.calibration;
      k.rows = c->get_or<int>("rows", k.rows, {2, 200});
      k.row_speed_fraction = c->get_or<double>("row_speed_fraction", k.row_speed_fraction, {0.01, 1.0});
      k.mount_s = c->get_or<double>("mount_s", k.mount_s, {0.0, 60.0});
      k.ack_timeout_s = c->get_or<double>("ack_timeout_s", k.ack_timeout_s, {0.01, 60.0});
      k.result_timeout_s = c->get_or<double>("result_timeout_s", k.result_timeout_s, {0.1, 3600.0});
      k.accept_max_rms_mm = c->get_or<double>("accept_max_rms_mm", k.accept_max_rms_mm, {0.01, 1000.0});
      k.accept_max_error_mm = c->get_or<double>("accept_max_error_mm", k.accept_max_error_mm, {0.01, 1000.0});
    }
    s.jog_speed_fraction = p->get_or<double>("jog_speed_fraction", s.jog_speed_fraction, {0.01, 1.0});
  }
  if (auto f = root.optional_child("camera_feed")) {
    f->reject_unknown_keys({"frame_rate_hz"});
    s.camera_frame_rate_hz = f->get_or<double>("frame_rate_hz", s.camera_frame_rate_hz, {1.0, 200.0});
  }
  for (const Vec2& slot : s.tripout.rack_slots_xy_m) {
    if (!vision::inverse(world.robot.geometry, slot, world.robot.theta3_grab_rad).ok()) {
      throw config::ConfigError(scenario_file, "plc.tripout.rack_slots", "a default rack slot is not reachable");
    }
  }
  return s;
}

}  // namespace tdh::sim
