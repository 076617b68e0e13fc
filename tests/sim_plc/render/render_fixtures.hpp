#pragma once
// World states for rendering tests: the LED tool at given joints, a hanging
// pipe at a given pose, clutter only.
#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/sim/world_state.hpp"

namespace tdh::sim::testing {

inline WorldState led_state(const World& w, const Joints& q) {
  WorldState s;
  s.true_joints = q;
  s.true_gripper_p0 = true_gripper_point(w.robot, q);
  s.led_tool_mounted = true;
  s.leds_on = true;
  s.true_led_points_m = true_led_points(w.robot, w.tool, q);
  return s;
}

// A pipe hanging through the gripper plane at (x0, y0), tilted by the small
// angles tilt_x, tilt_y (rad) from the vertical.
inline PipeState hanging_pipe(double x0, double y0, double tilt_x, double tilt_y) {
  PipeState p;
  p.segment.axis_dir = Vec3(std::tan(tilt_x), std::tan(tilt_y), 1.0).normalized();
  p.segment.length_m = 8.0;
  p.segment.bottom_m = Vec3(x0, y0, 0.0) - 3.0 / p.segment.axis_dir.z() * p.segment.axis_dir;
  p.grab_point_m = Vec3(x0, y0, 0.0);
  return p;
}

}  // namespace tdh::sim::testing
