#include "tdh/sim/plc/plant.hpp"

#include <cmath>

namespace tdh::sim::plc {

const char* to_string(GripperState g) {
  switch (g) {
    case GripperState::open: return "open";
    case GripperState::closing: return "closing";
    case GripperState::closed: return "closed";
    case GripperState::opening: return "opening";
  }
  return "?";
}

Plant::Plant(const World& world, PipesScenario pipes, PlantConfig cfg, const Joints& start, unsigned seed)
    : world_(world), pipes_(std::move(pipes), seed), cfg_(cfg), motion_(world.robot, start) {}

Vec3 Plant::true_gripper() const {
  return true_tool_point(0.0);
}

Vec3 Plant::true_tool_point(double height_m) const {
  RobotSpec r = world_.robot;
  if (!world_.noise.arm_sag) r.arm_error.size_m = 0.0;
  return sim::true_tool_point(r, motion_.position(), height_m, d2_direction_);
}

void Plant::close_gripper(double t_s) {
  if (gripper_ == GripperState::closed || gripper_ == GripperState::closing) return;
  gripper_ = GripperState::closing;
  gripper_done_s_ = t_s + cfg_.gripper_close_s;
}

void Plant::open_gripper(double t_s) {
  if (gripper_ == GripperState::open || gripper_ == GripperState::opening) return;
  gripper_ = GripperState::opening;
  gripper_done_s_ = t_s + cfg_.gripper_open_s;
  // The jaws let go at once; the pipe stands where it is released.
  pipes_.release_to_rack();
  lift_m_ = 0.0;
}

std::optional<GrabOutcome> Plant::take_grab_outcome() {
  auto o = outcome_;
  outcome_.reset();
  return o;
}

void Plant::step(double t_s, double /*dt_s*/) {
  // The radial drive's play (backlash_d2) sides with the last real motion.
  const double v = motion_.velocity().d2_m;
  if (std::abs(v) > 1e-6) d2_direction_ = v > 0.0 ? 1.0 : -1.0;
  if (gripper_ == GripperState::closing && t_s >= gripper_done_s_) {
    gripper_ = GripperState::closed;
    // The jaws meet the pipe at the instant they shut: judge the catch from
    // the truth, never from what the encoders or the vision box say.
    GrabOutcome o;
    o.pipe_id = pipes_.current_id();
    o.miss_m = pipes_.try_grab(t_s, true_gripper(), cfg_.grab_tolerance_m, &o.caught);
    outcome_ = o;
  } else if (gripper_ == GripperState::opening && t_s >= gripper_done_s_) {
    gripper_ = GripperState::open;
  }
  if (pipes_.holding()) pipes_.update_held(true_gripper(), lift_m_);
}

WorldState Plant::state(double t_s) const {
  WorldState s;
  s.t_s = t_s;
  s.true_joints = motion_.position();
  s.true_gripper_p0 = true_gripper();
  s.gripper_plane_z_m = 0.0;
  s.gripper_closed = gripper_ == GripperState::closed;
  s.led_tool_mounted = led_mounted_;
  s.leds_on = leds_on_ && led_mounted_;
  if (led_mounted_) {
    for (double h : world_.tool.led_heights_m) s.true_led_points_m.push_back(true_tool_point(h));
  }
  if (pipes_.has_current()) s.pipes.push_back(pipes_.state_at(t_s));
  s.racked = pipes_.racked();
  return s;
}

}  // namespace tdh::sim::plc
