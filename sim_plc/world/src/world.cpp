#include "tdh/sim/world.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace tdh::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;

vision::PinholeCamera build_camera(const RigSpec& rig, const CameraSpec& cam, double x_offset_m) {
  // Nominal pose: centre at (x_offset, -height, forward) in {1}; optical axis
  // tilted down by tilt_deg: in {1} "down" is +y1 and "ahead" is +z1.
  const Vec3 centre(x_offset_m, -rig.height_m, rig.forward_m);
  const double tilt = rig.tilt_deg * kDeg;
  const Vec3 forward(0.0, std::sin(tilt), std::cos(tilt));
  vision::PinholeCamera c = vision::camera_looking(centre, forward, Vec3::UnitX(), cam.focal_px,
                                                   cam.focal_px * cam.aspect, cam.principal_px.x(),
                                                   cam.principal_px.y(), cam.dist);
  // Misalignment: rotate the camera about its own axes (applied in the camera frame).
  const Eigen::Matrix3d m = (Eigen::AngleAxisd(cam.misalign_deg.z() * kDeg, Vec3::UnitZ()) *
                             Eigen::AngleAxisd(cam.misalign_deg.y() * kDeg, Vec3::UnitY()) *
                             Eigen::AngleAxisd(cam.misalign_deg.x() * kDeg, Vec3::UnitX()))
                                .toRotationMatrix();
  c.R = m * c.R;
  c.t = -c.R * centre;
  return c;
}

CameraSpec read_camera(const config::YamlReader& r, CameraSpec c) {
  r.reject_unknown_keys({"focal_px", "aspect", "principal_px", "k1", "k2", "misalign_deg"});
  c.focal_px = r.get_or<double>("focal_px", c.focal_px, {100.0, 10000.0});
  c.aspect = r.get_or<double>("aspect", c.aspect, {0.5, 2.0});
  if (r.has("principal_px")) {
    auto p = r.get_doubles("principal_px", 2);
    c.principal_px = {p[0], p[1]};
  }
  c.dist.k1 = r.get_or<double>("k1", c.dist.k1, {-1.0, 1.0});
  c.dist.k2 = r.get_or<double>("k2", c.dist.k2, {-1.0, 1.0});
  if (r.has("misalign_deg")) {
    auto m = r.get_doubles("misalign_deg", 3);
    for (double v : m) {
      if (std::abs(v) > 10.0) r.fail("misalign_deg", "misalignment above 10 deg is not a rig, it is a broken mount");
    }
    c.misalign_deg = {m[0], m[1], m[2]};
  }
  return c;
}

std::array<double, 2> read_interval(const config::YamlReader& r, const std::string& key, std::array<double, 2> def,
                                    double scale = 1.0) {
  if (!r.has(key)) return def;
  auto v = r.get_doubles(key, 2);
  if (!(v[0] < v[1])) r.fail(key, "expected [low, high] with low < high");
  return {v[0] * scale, v[1] * scale};
}

std::array<double, 3> read_triple(const config::YamlReader& r, const std::string& key, std::array<double, 3> def) {
  if (!r.has(key)) return def;
  auto v = r.get_doubles(key, 3);
  for (double x : v) {
    if (!(x > 0.0)) r.fail(key, "expected three positive numbers");
  }
  return {v[0], v[1], v[2]};
}
}  // namespace

vision::StereoRig build_rig(const RigSpec& spec) {
  vision::StereoRig rig;
  rig.image = spec.image;
  rig.left = build_camera(spec, spec.left, -spec.baseline_m / 2.0);
  rig.right = build_camera(spec, spec.right, spec.baseline_m / 2.0);
  return rig;
}

const char* to_string(ArmErrorShape s) {
  switch (s) {
    case ArmErrorShape::sag_retraction: return "sag_retraction";
    case ArmErrorShape::reach: return "reach";
    case ArmErrorShape::quadratic_d2: return "quadratic_d2";
    case ArmErrorShape::twist_theta3: return "twist_theta3";
    case ArmErrorShape::backlash_d2: return "backlash_d2";
  }
  return "?";
}

Vec3 true_tool_point(const RobotSpec& robot, const Joints& q, double height_m, double d2_direction) {
  const auto& lim = robot.geometry.limits;
  const double span = lim.d2_max_m - lim.d2_min_m;
  const ArmError& e = robot.arm_error;
  Joints qt = q;
  if (e.shape == ArmErrorShape::backlash_d2 && !e.none()) qt.d2_m -= 0.5 * e.size_m * (d2_direction < 0.0 ? -1.0 : 1.0);
  Vec3 p = vision::forward(robot.geometry, qt) + Vec3(0.0, 0.0, height_m);
  if (e.none() || !(span > 0.0)) return p;
  const double retracted = std::clamp((lim.d2_max_m - q.d2_m) / span, 0.0, 1.0);
  switch (e.shape) {
    case ArmErrorShape::sag_retraction: p.z() -= e.size_m * retracted; break;
    case ArmErrorShape::quadratic_d2: p.z() -= e.size_m * retracted * retracted; break;
    case ArmErrorShape::reach: {
      const double reach0 = lim.d2_min_m + robot.geometry.a3_m;  // straight ahead, fully retracted
      const Vec3 g = vision::forward(robot.geometry, q);
      p.z() -= e.size_m * (std::hypot(g.x(), g.y()) - reach0) / span;
      break;
    }
    case ArmErrorShape::twist_theta3: {
      // Torsion about the arm's axis u = (cos(t1 - t3), sin(t1 - t3), 0): the
      // bar leans towards n = (-sin(t1 - t3), cos(t1 - t3), 0).
      const double psi = (e.size_m / 1.0) * (q.theta3_rad + M_PI / 2.0) / (M_PI / 4.0);
      const double a = q.theta1_rad - q.theta3_rad;
      p += height_m * (std::sin(psi) * Vec3(-std::sin(a), std::cos(a), 0.0) + (std::cos(psi) - 1.0) * Vec3::UnitZ());
      break;
    }
    case ArmErrorShape::backlash_d2: break;
  }
  return p;
}

Vec3 true_gripper_point(const RobotSpec& robot, const Joints& q, double d2_direction) {
  return true_tool_point(robot, q, 0.0, d2_direction);
}

Vec3 true_marker_point(const RobotSpec& robot, const GripperMarkerSpec& marker, const Joints& q,
                       const Vec3& true_gripper_p0) {
  // The lean of the vertical part alone (a twist leans the bar); d2's
  // direction cancels out of the difference.
  const Vec3 lean = true_tool_point(robot, q, marker.offset.up_m) - true_tool_point(robot, q, 0.0);
  vision::MarkerOffset flat = marker.offset;
  flat.up_m = 0.0;
  return true_gripper_p0 + lean + vision::marker_offset_base(q, flat);
}

std::vector<Vec3> nominal_led_points(const RobotSpec& robot, const LedTool& tool, const Joints& q) {
  const Vec3 g = vision::forward(robot.geometry, q);
  std::vector<Vec3> out;
  for (double h : tool.led_heights_m) out.push_back(g + Vec3(0, 0, h));
  return out;
}

std::vector<Vec3> true_led_points(const RobotSpec& robot, const LedTool& tool, const Joints& q, double d2_direction) {
  std::vector<Vec3> out;
  for (double h : tool.led_heights_m) out.push_back(true_tool_point(robot, q, h, d2_direction));
  return out;
}

std::vector<Joints> reference_poses(const CalibrationSweep& s) {
  const int n = s.reference_poses;
  std::vector<Joints> out;
  if (n <= 0) return out;
  const int k = std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n)))));
  const bool skip_centre = k % 2 == 1 && k > 1 && n <= k * k - 1;
  struct Cell {
    double angle;
    Joints q;
  };
  std::vector<Cell> cells;
  const double c = 0.5 * (k - 1);
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) {
      if (skip_centre && i == (k - 1) / 2 && j == (k - 1) / 2) continue;
      const double u = k == 1 ? 0.5 : 0.1 + 0.8 * i / (k - 1);
      const double v = k == 1 ? 0.5 : 0.1 + 0.8 * j / (k - 1);
      cells.push_back({std::atan2(i - c, j - c),
                       {s.theta1_rad, s.d2_m[0] + u * (s.d2_m[1] - s.d2_m[0]),
                        s.theta3_rad[0] + v * (s.theta3_rad[1] - s.theta3_rad[0])}});
    }
  }
  std::stable_sort(cells.begin(), cells.end(), [](const Cell& a, const Cell& b) { return a.angle < b.angle; });
  for (int i = 0; i < n && i < static_cast<int>(cells.size()); ++i) out.push_back(cells[static_cast<std::size_t>(i)].q);
  return out;
}

World default_world() {
  World w;
  w.rig_spec.left.dist = {0.018, 0.0};
  w.rig_spec.right.dist = {0.020, 0.0};
  w.rig_spec.right.principal_px = {322.0, 241.0};
  w.rig_spec.right.misalign_deg = {0.15, 0.05, 0.3};
  w.robot.arm_error = {ArmErrorShape::sag_retraction, 0.01};
  w.rig = build_rig(w.rig_spec);
  return w;
}

World load_world(const std::string& scenario_file) {
  using config::YamlReader;
  World w = default_world();
  YamlReader root = YamlReader::load_file(scenario_file);
  w.name = root.get_or<std::string>("name", w.name);
  w.seed = root.get_or<unsigned>("seed", w.seed);

  if (auto world = root.optional_child("world")) {
    world->reject_unknown_keys({"rig", "robot", "tool", "gripper_marker", "noise"});
    if (auto rig = world->optional_child("rig")) {
      rig->reject_unknown_keys({"image", "baseline_m", "height_m", "forward_m", "tilt_deg", "left", "right"});
      RigSpec& s = w.rig_spec;
      if (auto img = rig->optional_child("image")) {
        img->reject_unknown_keys({"width", "height"});
        s.image.width = img->get<int>("width", {16, 8192});
        s.image.height = img->get<int>("height", {16, 8192});
      }
      s.baseline_m = rig->get_or<double>("baseline_m", s.baseline_m, {0.05, 3.0});
      s.height_m = rig->get_or<double>("height_m", s.height_m, {0.2, 10.0});
      s.forward_m = rig->get_or<double>("forward_m", s.forward_m, {-2.0, 2.0});
      s.tilt_deg = rig->get_or<double>("tilt_deg", s.tilt_deg, {0.0, 89.0});
      if (auto l = rig->optional_child("left")) s.left = read_camera(*l, s.left);
      if (auto r = rig->optional_child("right")) s.right = read_camera(*r, s.right);
    }
    if (auto robot = world->optional_child("robot")) {
      robot->reject_unknown_keys(
          {"a3_m", "theta3_grab_deg", "limits", "max_velocity", "max_acceleration", "sag_max_drop_m", "arm_error"});
      RobotSpec& r = w.robot;
      r.geometry.a3_m = robot->get_or<double>("a3_m", r.geometry.a3_m, {0.05, 5.0});
      r.theta3_grab_rad = robot->get_or<double>("theta3_grab_deg", r.theta3_grab_rad / kDeg, {-360, 360}) * kDeg;
      if (auto lim = robot->optional_child("limits")) {
        lim->reject_unknown_keys({"theta1_deg", "d2_m", "theta3_deg"});
        auto& L = r.geometry.limits;
        auto t1 = read_interval(*lim, "theta1_deg", {L.theta1_min_rad / kDeg, L.theta1_max_rad / kDeg});
        auto d2 = read_interval(*lim, "d2_m", {L.d2_min_m, L.d2_max_m});
        auto t3 = read_interval(*lim, "theta3_deg", {L.theta3_min_rad / kDeg, L.theta3_max_rad / kDeg});
        L = {t1[0] * kDeg, t1[1] * kDeg, d2[0], d2[1], t3[0] * kDeg, t3[1] * kDeg};
      }
      r.max_velocity = read_triple(*robot, "max_velocity", r.max_velocity);
      r.max_acceleration = read_triple(*robot, "max_acceleration", r.max_acceleration);
      if (robot->has("sag_max_drop_m") && robot->has("arm_error")) {
        robot->fail("arm_error", "give either sag_max_drop_m (the linear sag in retraction) or arm_error, not both");
      }
      if (robot->has("sag_max_drop_m")) {
        r.arm_error = {ArmErrorShape::sag_retraction, robot->get<double>("sag_max_drop_m", {0.0, 0.2})};
      }
      if (auto ae = robot->optional_child("arm_error")) {
        ae->reject_unknown_keys({"shape", "size_m"});
        const std::string shape = ae->get<std::string>("shape");
        bool known = false;
        for (ArmErrorShape s : {ArmErrorShape::sag_retraction, ArmErrorShape::reach, ArmErrorShape::quadratic_d2,
                                ArmErrorShape::twist_theta3, ArmErrorShape::backlash_d2}) {
          if (shape == to_string(s)) {
            r.arm_error.shape = s;
            known = true;
          }
        }
        if (!known) {
          ae->fail("shape", "expected one of sag_retraction, reach, quadratic_d2, twist_theta3, backlash_d2");
        }
        r.arm_error.size_m = ae->get<double>("size_m", {0.0, 0.2});
      }
    }
    if (auto tool = world->optional_child("tool")) {
      tool->reject_unknown_keys({"led_heights_m", "led_radius_m", "plate_width_m", "plate_height_m"});
      if (tool->has("led_heights_m")) {
        YAML::Node n = tool->node()["led_heights_m"];
        if (!n.IsSequence() || n.size() < 1 || n.size() > 16) tool->fail("led_heights_m", "expected 1 to 16 heights");
        w.tool.led_heights_m = tool->get_doubles("led_heights_m", n.size());
        for (std::size_t i = 1; i < w.tool.led_heights_m.size(); ++i) {
          if (!(w.tool.led_heights_m[i] > w.tool.led_heights_m[i - 1])) {
            tool->fail("led_heights_m", "heights must increase from the bottom LED to the top LED");
          }
        }
      }
      w.tool.led_radius_m = tool->get_or<double>("led_radius_m", w.tool.led_radius_m, {0.001, 0.05});
      w.tool.plate_width_m = tool->get_or<double>("plate_width_m", w.tool.plate_width_m, {0.01, 1.0});
      w.tool.plate_height_m = tool->get_or<double>("plate_height_m", w.tool.plate_height_m, {0.01, 2.0});
    }
    if (auto gm = world->optional_child("gripper_marker")) {
      gm->reject_unknown_keys({"enabled", "offset_m"});
      w.marker.enabled = gm->get_or<bool>("enabled", w.marker.enabled);
      if (gm->has("offset_m")) {
        const auto o = gm->get_doubles("offset_m", 3);
        for (std::size_t i = 0; i < 3; ++i) {
          if (!(std::abs(o[i]) <= 1.0)) gm->fail("offset_m", "each of along, side, up must be within 1 m");
        }
        w.marker.offset = {o[0], o[1], o[2]};
      }
    }
    if (auto noise = world->optional_child("noise")) {
      noise->reject_unknown_keys({"pixel_sigma_px", "encoder_theta_resolution_rad", "encoder_d2_resolution_m",
                                  "timing_jitter_s", "outlier_fraction", "outlier_min_px", "outlier_max_px",
                                  "arm_sag"});
      NoiseSpec& n = w.noise;
      n.pixel_sigma_px = noise->get_or<double>("pixel_sigma_px", n.pixel_sigma_px, {0.0, 20.0});
      n.encoder_theta_resolution_rad =
          noise->get_or<double>("encoder_theta_resolution_rad", n.encoder_theta_resolution_rad, {0.0, 0.1});
      n.encoder_d2_resolution_m = noise->get_or<double>("encoder_d2_resolution_m", n.encoder_d2_resolution_m, {0.0, 0.1});
      n.timing_jitter_s = noise->get_or<double>("timing_jitter_s", n.timing_jitter_s, {0.0, 1.0});
      n.outlier_fraction = noise->get_or<double>("outlier_fraction", n.outlier_fraction, {0.0, 0.5});
      n.outlier_min_px = noise->get_or<double>("outlier_min_px", n.outlier_min_px, {0.0, 1000.0});
      n.outlier_max_px = noise->get_or<double>("outlier_max_px", n.outlier_max_px, {n.outlier_min_px, 1000.0});
      n.arm_sag = noise->get_or<bool>("arm_sag", n.arm_sag);
    }
  }
  w.rig = build_rig(w.rig_spec);

  if (auto cal = root.optional_child("calibration")) {
    cal->reject_unknown_keys(
        {"theta1_deg", "d2_m", "theta3_deg", "samples", "holdout_samples", "reference_poses", "survey_sigma_m"});
    CalibrationSweep& s = w.sweep;
    s.theta1_rad = cal->get_or<double>("theta1_deg", s.theta1_rad / kDeg, {-180, 180}) * kDeg;
    s.d2_m = read_interval(*cal, "d2_m", s.d2_m);
    s.theta3_rad = read_interval(*cal, "theta3_deg", {s.theta3_rad[0] / kDeg, s.theta3_rad[1] / kDeg}, kDeg);
    s.samples = cal->get_or<int>("samples", s.samples, {6, 1000000});
    s.holdout_samples = cal->get_or<int>("holdout_samples", s.holdout_samples, {0, 1000000});
    s.reference_poses = cal->get_or<int>("reference_poses", s.reference_poses, {0, 400});
    s.survey_sigma_m = cal->get_or<double>("survey_sigma_m", s.survey_sigma_m, {0.0, 0.1});
  }
  if (auto val = root.optional_child("validation")) {
    val->reject_unknown_keys({"led_height_m", "theta1_deg", "samples_per_area", "areas"});
    ValidationSpec& v = w.validation;
    v.led_height_m = val->get_or<double>("led_height_m", v.led_height_m, {-1.0, 2.0});
    v.theta1_rad = read_interval(*val, "theta1_deg", {v.theta1_rad[0] / kDeg, v.theta1_rad[1] / kDeg}, kDeg);
    v.samples_per_area = val->get_or<int>("samples_per_area", v.samples_per_area, {1, 1000000});
    if (val->has("areas")) {
      v.areas.clear();
      for (const auto& a : val->sequence("areas")) {
        a.reject_unknown_keys({"name", "x_m", "y_m"});
        v.areas.push_back({a.get<std::string>("name"), read_interval(a, "x_m", {0, 0}), read_interval(a, "y_m", {0, 0})});
      }
    }
  }
  return w;
}

}  // namespace tdh::sim
