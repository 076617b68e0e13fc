#pragma once
// The motion controller of the soft PLC (thesis Appendix A: the PLC passes the
// joint set-points of the vision box to the motion controller, which closes
// the joint loops). Per joint: velocity- and acceleration-limited tracking of
// the latest target, the target clamped to the joint limits, and a controlled
// stop that decelerates at the joint's maximum acceleration.
//
// Plain data in, plain data out; the caller owns time (dt_s per step).
#include "tdh/sim/world.hpp"

#include <array>

namespace tdh::sim::plc {

struct AxisLimits {
  double min = 0.0, max = 0.0;  // position (rad or m)
  double max_velocity = 1.0;    // per second
  double max_acceleration = 1.0;  // per second squared
};

struct AxisState {
  double position = 0.0;
  double velocity = 0.0;
};

// One joint. The profile: each step the velocity moves towards
//   v* = sign(e) min(v_max, sqrt(2 a_max |e|), |e| / dt)
// by at most a_max dt, so |v| <= v_max and |dv/dt| <= a_max always; the
// sqrt term brakes in time to stop at the target (the discrete trapezoid).
class Axis {
 public:
  explicit Axis(AxisLimits lim, double position = 0.0);
  // One step towards `target` (clamped to the limits) with speed scaled by speed_fraction (0, 1].
  // target_velocity: how fast the target itself moves (velocity feed-
  // forward): the axis closes the gap on top of it, so a target moving at a
  // steady speed is followed without the lag of chasing a fixed point
  // (v^2 / 2a behind: 25 mm at 0.22 m/s and 1 m/s^2).
  void track(double target, double dt_s, double speed_fraction = 1.0, double target_velocity = 0.0);
  // One step of a controlled stop: decelerate at max acceleration to zero velocity.
  void stop(double dt_s);
  const AxisState& state() const { return s_; }
  const AxisLimits& limits() const { return lim_; }
  double clamp(double target) const;
  void reset(double position);

 private:
  void integrate(double v_new, double dt_s);
  AxisLimits lim_;
  AxisState s_;
};

enum class MotionMode : std::uint8_t { tracking, stopping, stopped };
const char* to_string(MotionMode m);

class MotionController {
 public:
  MotionController(const RobotSpec& robot, const Joints& start);
  void track(const Joints& target, double dt_s, double speed_fraction = 1.0,
             const Joints& target_velocity = {0.0, 0.0, 0.0});
  void stop(double dt_s);
  Joints position() const;
  Joints velocity() const;
  Joints target() const { return target_; }
  MotionMode mode() const { return mode_; }
  bool at_rest(double vel_eps = 1e-6) const;
  // Every joint within pos_eps of `target` (after clamping) and at rest.
  bool reached(const Joints& target, double pos_eps = 1e-5) const;
  const std::array<Axis, 3>& axes() const { return axes_; }
  Joints clamp(const Joints& q) const;

 private:
  std::array<Axis, 3> axes_;
  Joints target_;
  MotionMode mode_ = MotionMode::stopped;
};

}  // namespace tdh::sim::plc
