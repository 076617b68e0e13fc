#include "tdh/sim/world_state.hpp"

#include "tdh/drivers/clock.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>

namespace tdh::sim {

double monotonic_now_s() { return drivers::monotonic_s(); }

std::optional<Vec3> plane_crossing(const PipeSegment& pipe, double plane_z_m) {
  const double dz = pipe.axis_dir.z();
  if (std::abs(dz) < 1e-6) return std::nullopt;
  const double s = (plane_z_m - pipe.bottom_m.z()) / dz;
  if (s < 0.0 || s > pipe.length_m) return std::nullopt;
  return pipe.bottom_m + s * pipe.axis_dir;
}

namespace {
Vec3 lerp(const Vec3& a, const Vec3& b, double u) { return a + u * (b - a); }

Vec3 lerp_dir(const Vec3& a, const Vec3& b, double u) {
  Vec3 d = lerp(a, b, u);
  const double n = d.norm();
  return n > 1e-12 ? Vec3(d / n) : a;
}

PipeSegment lerp_segment(const PipeSegment& a, const PipeSegment& b, double u) {
  PipeSegment s = a;
  s.bottom_m = lerp(a.bottom_m, b.bottom_m, u);
  s.axis_dir = lerp_dir(a.axis_dir, b.axis_dir, u);
  s.length_m = a.length_m + u * (b.length_m - a.length_m);
  return s;
}
}  // namespace

namespace {
// The continuous fields of a and b blended at u (u > 1 extrapolates), the
// discrete ones (flags, pipe list, racked list) from `base`.
WorldState blend(const WorldState& base, const WorldState& a, const WorldState& b, double u, double t_s) {
  WorldState s = base;
  s.t_s = t_s;
  auto lj = [u](double x, double y) { return x + u * (y - x); };
  s.true_joints = {lj(a.true_joints.theta1_rad, b.true_joints.theta1_rad), lj(a.true_joints.d2_m, b.true_joints.d2_m),
                   lj(a.true_joints.theta3_rad, b.true_joints.theta3_rad)};
  s.true_gripper_p0 = lerp(a.true_gripper_p0, b.true_gripper_p0, u);
  if (a.true_led_points_m.size() == b.true_led_points_m.size() &&
      s.true_led_points_m.size() == a.true_led_points_m.size()) {
    for (std::size_t i = 0; i < s.true_led_points_m.size(); ++i) {
      s.true_led_points_m[i] = lerp(a.true_led_points_m[i], b.true_led_points_m[i], u);
    }
  }
  auto find = [](const WorldState& w, std::uint32_t id) {
    return std::find_if(w.pipes.begin(), w.pipes.end(), [&](const PipeState& q) { return q.id == id; });
  };
  for (PipeState& p : s.pipes) {
    const auto pa = find(a, p.id), pb = find(b, p.id);
    if (pa == a.pipes.end() || pb == b.pipes.end()) continue;
    p.segment = lerp_segment(pa->segment, pb->segment, u);
    p.grab_point_m = lerp(pa->grab_point_m, pb->grab_point_m, u);
  }
  return s;
}
}  // namespace

WorldState interpolate(const WorldState& a, const WorldState& b, double t_s) {
  const double span = b.t_s - a.t_s;
  if (!(span > 0.0)) {
    WorldState s = a;
    s.t_s = t_s;
    return s;
  }
  return blend(a, a, b, std::clamp((t_s - a.t_s) / span, 0.0, 1.0), t_s);
}

WorldTimeline::WorldTimeline(std::size_t capacity, double hold_s)
    : capacity_(std::max<std::size_t>(capacity, 2)), hold_s_(hold_s) {}

void WorldTimeline::push(WorldState s) {
  std::lock_guard lock(mu_);
  if (!hist_.empty() && s.t_s < hist_.back().t_s) return;
  hist_.push_back(std::move(s));
  while (hist_.size() > capacity_) hist_.pop_front();
}

std::optional<WorldState> WorldTimeline::at(double t_s) const {
  std::lock_guard lock(mu_);
  if (hist_.empty() || !std::isfinite(t_s)) return std::nullopt;
  if (t_s < hist_.front().t_s) return std::nullopt;
  if (t_s >= hist_.back().t_s) {
    if (t_s > hist_.back().t_s + hold_s_) return std::nullopt;
    const WorldState& b = hist_.back();
    if (hist_.size() < 2 || !(b.t_s > hist_[hist_.size() - 2].t_s)) {
      WorldState s = b;
      s.t_s = t_s;
      return s;
    }
    // A camera exposes between two PLC scans: the world has moved on since
    // the newest scan, at the velocity of the last one (holding the newest
    // state instead showed the tool up to a scan late, 5 ms on average,
    // which at a 1 m/s sweep put millimetres of error into the calibration).
    const WorldState& a = hist_[hist_.size() - 2];
    return blend(b, a, b, (t_s - a.t_s) / (b.t_s - a.t_s), t_s);
  }
  // First sample later than t_s; the one before it is <= t_s.
  auto hi = std::upper_bound(hist_.begin(), hist_.end(), t_s,
                             [](double t, const WorldState& w) { return t < w.t_s; });
  return interpolate(*(hi - 1), *hi, t_s);
}

std::optional<WorldState> WorldTimeline::latest() const {
  std::lock_guard lock(mu_);
  if (hist_.empty()) return std::nullopt;
  return hist_.back();
}

std::size_t WorldTimeline::size() const {
  std::lock_guard lock(mu_);
  return hist_.size();
}

}  // namespace tdh::sim
