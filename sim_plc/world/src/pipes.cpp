#include "tdh/sim/pipes.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tdh::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;

std::array<double, 2> read_interval(const config::YamlReader& r, const std::string& key, std::array<double, 2> def) {
  if (!r.has(key)) return def;
  auto v = r.get_doubles(key, 2);
  if (!(v[0] <= v[1])) r.fail(key, "expected [low, high] with low <= high");
  return {v[0], v[1]};
}

ClutterPipe clutter(double x, double y, double diameter, double albedo) {
  ClutterPipe c;
  c.segment.bottom_m = {x, y, -2.0};
  c.segment.axis_dir = {0.0, 0.0, 1.0};
  c.segment.length_m = 6.0;
  c.segment.diameter_m = diameter;
  c.segment.albedo = albedo;
  return c;
}
}  // namespace

PipesScenario default_pipes() {
  PipesScenario s;
  // Stands racked in the fingers beside the workspace: two as dark and as
  // wide as the target (the detector must not lock on them when the target
  // is in view), a wider drill collar and lighter, thinner ones.
  s.clutter.racked = {clutter(-0.62, 2.10, 0.073, 0.12), clutter(-0.71, 2.12, 0.073, 0.12),
                      clutter(0.64, 2.15, 0.114, 0.18), clutter(0.74, 2.18, 0.089, 0.35),
                      clutter(-0.58, 1.35, 0.060, 0.55)};
  return s;
}

PipesScenario load_pipes(const std::string& scenario_file) {
  using config::YamlReader;
  PipesScenario s = default_pipes();
  YamlReader root = YamlReader::load_file(scenario_file);
  if (auto p = root.optional_child("pipes")) {
    p->reject_unknown_keys({"present", "diameter_m", "albedo", "length_m", "below_plane_m", "pivot_height_m", "x_m",
                            "y_m", "positions", "max_tilt_deg", "sway_amplitude_m", "sway_frequency_hz",
                            "lift_speed_m_s", "lift_travel_m", "racked_clear_m"});
    PipeSpec& ps = s.pipe;
    ps.present = p->get_or<bool>("present", ps.present);
    ps.diameter_m = p->get_or<double>("diameter_m", ps.diameter_m, {0.02, 0.5});
    ps.albedo = p->get_or<double>("albedo", ps.albedo, {0.0, 1.0});
    ps.length_m = p->get_or<double>("length_m", ps.length_m, {1.0, 40.0});
    ps.below_plane_m = p->get_or<double>("below_plane_m", ps.below_plane_m, {0.5, ps.length_m - 0.5});
    ps.pivot_height_m = p->get_or<double>("pivot_height_m", ps.pivot_height_m, {2.5, 40.0});
    ps.x_m = read_interval(*p, "x_m", ps.x_m);
    ps.y_m = read_interval(*p, "y_m", ps.y_m);
    if (p->has("positions")) {
      ps.positions.clear();
      for (const auto& e : p->sequence("positions")) {
        e.reject_unknown_keys({"x_m", "y_m"});
        ps.positions.emplace_back(e.get<double>("x_m", {-5.0, 5.0}), e.get<double>("y_m", {-5.0, 5.0}));
      }
    }
    ps.max_tilt_rad = p->get_or<double>("max_tilt_deg", ps.max_tilt_rad / kDeg, {0.0, 10.0}) * kDeg;
    ps.sway_amplitude_m = p->get_or<double>("sway_amplitude_m", ps.sway_amplitude_m, {0.0, 0.5});
    ps.sway_frequency_hz = p->get_or<double>("sway_frequency_hz", ps.sway_frequency_hz, {0.0, 5.0});
    ps.lift_speed_m_s = p->get_or<double>("lift_speed_m_s", ps.lift_speed_m_s, {0.0, 5.0});
    ps.lift_travel_m = p->get_or<double>("lift_travel_m", ps.lift_travel_m, {0.0, ps.below_plane_m - 0.2});
    ps.racked_clear_m = p->get_or<double>("racked_clear_m", ps.racked_clear_m, {0.0, 3.0});
  }
  if (root.has("clutter")) {
    s.clutter.racked.clear();
    for (const auto& c : root.sequence("clutter")) {
      c.reject_unknown_keys({"x_m", "y_m", "diameter_m", "albedo", "bottom_z_m", "length_m"});
      ClutterPipe cp = clutter(c.get<double>("x_m", {-10.0, 10.0}), c.get<double>("y_m", {-10.0, 10.0}),
                               c.get_or<double>("diameter_m", 0.073, {0.02, 0.5}),
                               c.get_or<double>("albedo", 0.12, {0.0, 1.0}));
      cp.segment.bottom_m.z() = c.get_or<double>("bottom_z_m", cp.segment.bottom_m.z(), {-20.0, 0.0});
      cp.segment.length_m = c.get_or<double>("length_m", cp.segment.length_m, {0.5, 40.0});
      s.clutter.racked.push_back(cp);
    }
  }
  return s;
}

PipeField::PipeField(PipesScenario scenario, unsigned seed)
    : scenario_(std::move(scenario)), rng_(seed), racked_(scenario_.clutter.racked) {
  current_.visible = false;
}

void PipeField::present_next(double t_s) {
  const PipeSpec& ps = scenario_.pipe;
  if (!ps.present) return;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  if (next_position_ < ps.positions.size()) {
    rest_xy_ = ps.positions[next_position_++];
  } else {
    rest_xy_ = {ps.x_m[0] + u01(rng_) * (ps.x_m[1] - ps.x_m[0]), ps.y_m[0] + u01(rng_) * (ps.y_m[1] - ps.y_m[0])};
  }
  const double tilt = u01(rng_) * ps.max_tilt_rad;
  const double tilt_az = u01(rng_) * 2.0 * M_PI;
  tilt_xy_ = {std::tan(tilt) * std::cos(tilt_az), std::tan(tilt) * std::sin(tilt_az)};
  const double sway_az = u01(rng_) * M_PI;
  sway_dir_ = {std::cos(sway_az), std::sin(sway_az)};
  sway_phase_rad_ = u01(rng_) * 2.0 * M_PI;
  presented_t_s_ = t_s;
  current_ = PipeState{};
  current_.id = next_id_++;
  current_.visible = true;
  current_.is_target = true;
  current_.held = false;
  current_.segment.diameter_m = ps.diameter_m;
  current_.segment.albedo = ps.albedo;
  current_.segment.length_m = ps.length_m;
}

void PipeField::clear_current() { current_.visible = false; }

PipeState PipeField::state_at(double t_s) const {
  PipeState s = current_;
  if (!s.visible) return s;
  const PipeSpec& ps = scenario_.pipe;
  if (s.held) {
    s.grab_point_m = {held_g0_.x(), held_g0_.y(), 0.0};
    s.segment.axis_dir = {0.0, 0.0, 1.0};
    s.segment.bottom_m = s.grab_point_m + Vec3(0.0, 0.0, -(held_below_m_ - held_lift_m_));
    return s;
  }
  // Pendulum sway of the hanging stand about the elevator (thesis 1.1: the
  // stand swings while it is pulled); small angles, so the crossing point
  // moves sinusoidally along the sway direction.
  const double dt = t_s - presented_t_s_;
  const double sway = ps.sway_amplitude_m * std::sin(2.0 * M_PI * ps.sway_frequency_hz * dt + sway_phase_rad_);
  const Vec2 c = rest_xy_ + sway * sway_dir_;
  const Vec3 crossing(c.x(), c.y(), 0.0);
  const Vec3 pivot(rest_xy_.x() + tilt_xy_.x() * ps.pivot_height_m, rest_xy_.y() + tilt_xy_.y() * ps.pivot_height_m,
                   ps.pivot_height_m);
  const Vec3 dir = (pivot - crossing).normalized();
  const double lifted = std::min(std::max(dt, 0.0) * ps.lift_speed_m_s, ps.lift_travel_m);
  const double below = ps.below_plane_m - lifted;
  s.grab_point_m = crossing;
  s.segment.axis_dir = dir;
  s.segment.bottom_m = crossing - (below / dir.z()) * dir;
  return s;
}

double PipeField::try_grab(double t_s, const Vec3& g0, double tolerance_m, bool* caught) {
  *caught = false;
  if (!current_.visible || current_.held) return std::numeric_limits<double>::infinity();
  const PipeState s = state_at(t_s);
  const double miss = (s.grab_point_m.head<2>() - g0.head<2>()).norm();
  if (miss <= tolerance_m) {
    *caught = true;
    held_below_m_ = -s.segment.bottom_m.z();
    held_g0_ = g0;
    held_lift_m_ = 0.0;
    current_.held = true;
  }
  return miss;
}

void PipeField::update_held(const Vec3& g0, double lift_m) {
  held_g0_ = g0;
  held_lift_m_ = lift_m;
}

void PipeField::release_to_rack() {
  if (!current_.visible || !current_.held) return;
  ClutterPipe c;
  c.segment = state_at(0.0).segment;
  // One stand per place in the fingers: a stand racked where an earlier one
  // of this run stands replaces it (the rack program cycles through its
  // slots), so a long run does not pile up stands for the renderer to draw.
  const auto first_of_run = racked_.begin() + static_cast<std::ptrdiff_t>(scenario_.clutter.racked.size());
  racked_.erase(std::remove_if(first_of_run, racked_.end(),
                               [&](const ClutterPipe& r) {
                                 return (r.segment.bottom_m - c.segment.bottom_m).head<2>().norm() <
                                        c.segment.diameter_m;
                               }),
                racked_.end());
  racked_.push_back(c);
  current_.visible = false;
  current_.held = false;
}

}  // namespace tdh::sim
