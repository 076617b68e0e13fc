#include "tdh/sim/plc/motion.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::sim::plc {

Axis::Axis(AxisLimits lim, double position) : lim_(lim) { s_.position = clamp(position); }

double Axis::clamp(double target) const { return std::clamp(target, lim_.min, lim_.max); }

void Axis::reset(double position) { s_ = {clamp(position), 0.0}; }

void Axis::integrate(double v_new, double dt_s) {
  // Semi-implicit Euler: the step travels at the new velocity, so the final
  // |e| / dt step lands exactly on the target.
  s_.velocity = v_new;
  s_.position += v_new * dt_s;
  if (s_.position <= lim_.min || s_.position >= lim_.max) {
    // A hard limit is never crossed (only reachable by rounding near a
    // clamped target); the axis stops there.
    s_.position = std::clamp(s_.position, lim_.min, lim_.max);
    s_.velocity = 0.0;
  }
}

void Axis::track(double target, double dt_s, double speed_fraction, double target_velocity) {
  if (!(dt_s > 0.0)) return;
  const double vmax = lim_.max_velocity * std::clamp(speed_fraction, 1e-3, 1.0);
  const double amax = lim_.max_acceleration;
  const double e = clamp(target) - s_.position;
  const double vff = std::isfinite(target_velocity) ? std::clamp(target_velocity, -vmax, vmax) : 0.0;
  // In the target's moving frame the gap is closed as for a fixed target.
  // The braking curve is evaluated one step ahead (|e| less one step of
  // relative travel) so that discretisation never asks for more than a_max.
  const double dist = std::max(std::abs(e) - std::abs(s_.velocity - vff) * dt_s, 0.0);
  const double v_rel = std::min({vmax, std::sqrt(2.0 * amax * dist), std::abs(e) / dt_s});
  const double v_star = std::clamp(vff + std::copysign(v_rel, e), -vmax, vmax);
  const double dv = std::clamp(v_star - s_.velocity, -amax * dt_s, amax * dt_s);
  integrate(s_.velocity + dv, dt_s);
}

void Axis::stop(double dt_s) {
  if (!(dt_s > 0.0)) return;
  const double dv = std::clamp(-s_.velocity, -lim_.max_acceleration * dt_s, lim_.max_acceleration * dt_s);
  integrate(s_.velocity + dv, dt_s);
}

const char* to_string(MotionMode m) {
  switch (m) {
    case MotionMode::tracking: return "tracking";
    case MotionMode::stopping: return "stopping";
    case MotionMode::stopped: return "stopped";
  }
  return "?";
}

namespace {
std::array<Axis, 3> make_axes(const RobotSpec& r, const Joints& q) {
  const auto& L = r.geometry.limits;
  return {Axis({L.theta1_min_rad, L.theta1_max_rad, r.max_velocity[0], r.max_acceleration[0]}, q.theta1_rad),
          Axis({L.d2_min_m, L.d2_max_m, r.max_velocity[1], r.max_acceleration[1]}, q.d2_m),
          Axis({L.theta3_min_rad, L.theta3_max_rad, r.max_velocity[2], r.max_acceleration[2]}, q.theta3_rad)};
}
}  // namespace

MotionController::MotionController(const RobotSpec& robot, const Joints& start)
    : axes_(make_axes(robot, start)), target_(position()) {}

Joints MotionController::clamp(const Joints& q) const {
  return {axes_[0].clamp(q.theta1_rad), axes_[1].clamp(q.d2_m), axes_[2].clamp(q.theta3_rad)};
}

void MotionController::track(const Joints& target, double dt_s, double speed_fraction, const Joints& v) {
  target_ = clamp(target);
  axes_[0].track(target_.theta1_rad, dt_s, speed_fraction, v.theta1_rad);
  axes_[1].track(target_.d2_m, dt_s, speed_fraction, v.d2_m);
  axes_[2].track(target_.theta3_rad, dt_s, speed_fraction, v.theta3_rad);
  mode_ = MotionMode::tracking;
}

void MotionController::stop(double dt_s) {
  for (Axis& a : axes_) a.stop(dt_s);
  mode_ = at_rest() ? MotionMode::stopped : MotionMode::stopping;
  target_ = position();
}

Joints MotionController::position() const {
  return {axes_[0].state().position, axes_[1].state().position, axes_[2].state().position};
}
Joints MotionController::velocity() const {
  return {axes_[0].state().velocity, axes_[1].state().velocity, axes_[2].state().velocity};
}

bool MotionController::at_rest(double vel_eps) const {
  return std::all_of(axes_.begin(), axes_.end(), [&](const Axis& a) { return std::abs(a.state().velocity) <= vel_eps; });
}

bool MotionController::reached(const Joints& target, double pos_eps) const {
  const Joints t = clamp(target);
  const Joints p = position();
  return at_rest() && std::abs(t.theta1_rad - p.theta1_rad) <= pos_eps && std::abs(t.d2_m - p.d2_m) <= pos_eps &&
         std::abs(t.theta3_rad - p.theta3_rad) <= pos_eps;
}

}  // namespace tdh::sim::plc
