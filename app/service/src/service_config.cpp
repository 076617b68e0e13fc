#include "tdh/service/service_config.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <array>
#include <filesystem>
#include <cmath>

namespace tdh::service {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The `camera` section itself belongs to drivers/camera (source_config.hpp);
// the service's camera watchdog lives in `health`.
void parse_camera(const config::YamlReader& r, CameraHealthConfig& c) {
  c.timeout_s = r.get_or("camera_timeout_s", c.timeout_s, {0.005, 10.0});
}

// [min, max] with min < max, scaled by unit.
void pair_key(const config::YamlReader& r, const char* key, std::array<double, 2>& v, double unit = 1.0) {
  if (!r.has(key)) return;
  const auto p = r.get_doubles(key, 2);
  if (!(p[0] < p[1])) r.fail(key, "expected [min, max] with min < max");
  v = {p[0] * unit, p[1] * unit};
}

// detect.pipe: what a pipe is on this rig (its diameter, where it can be
// and where it is presented) and the band detector's thresholds.
void parse_detect_pipe(const config::YamlReader& r, vision::PipeLocatorConfig& c) {
  r.reject_unknown_keys({"diameter_m", "width_tolerance", "diameter_tolerance", "max_width_ratio_gap",
                         "max_width_spread", "lateral_m", "forward_m", "height_m", "workspace_x0_m", "workspace_y0_m",
                         "max_tilt_deg", "min_3d_points", "min_confidence", "ambiguity_m", "row_step",
                         "min_contrast_dn", "threshold_share", "max_gap_px", "min_internal_step_dn",
                         "light_pass_drop_share"});
  c.pipe_diameter_m = r.get_or("diameter_m", c.pipe_diameter_m, {0.01, 0.6});
  c.width_tolerance = r.get_or("width_tolerance", c.width_tolerance, {0.01, 0.9});
  c.diameter_tolerance = r.get_or("diameter_tolerance", c.diameter_tolerance, {0.01, 0.9});
  c.max_width_ratio_gap = r.get_or("max_width_ratio_gap", c.max_width_ratio_gap, {0.0, 0.9});
  c.max_width_spread = r.get_or("max_width_spread", c.max_width_spread, {0.0, 0.9});
  c.lateral_m = r.get_or("lateral_m", c.lateral_m, {0.05, 10.0});
  pair_key(r, "forward_m", c.forward_m);
  pair_key(r, "height_m", c.height_m);
  pair_key(r, "workspace_x0_m", c.workspace_x0_m);
  pair_key(r, "workspace_y0_m", c.workspace_y0_m);
  c.max_tilt_rad = r.get_or("max_tilt_deg", c.max_tilt_rad / kDeg, {0.0, 89.0}) * kDeg;
  c.min_3d_points = r.get_or("min_3d_points", c.min_3d_points, {3, 100000});
  c.min_confidence = r.get_or("min_confidence", c.min_confidence, {0.0, 1.0});
  c.ambiguity_m = r.get_or("ambiguity_m", c.ambiguity_m, {0.0, 10.0});
  c.scan.row_step = r.get_or("row_step", c.scan.row_step, {1, 64});
  c.scan.min_contrast_dn = r.get_or("min_contrast_dn", c.scan.min_contrast_dn, {1, 255});
  c.scan.threshold_share = r.get_or("threshold_share", c.scan.threshold_share, {0.05, 0.95});
  c.scan.max_gap_px = r.get_or("max_gap_px", c.scan.max_gap_px, {0, 64});
  c.scan.min_internal_step_dn = r.get_or("min_internal_step_dn", c.scan.min_internal_step_dn, {1, 255});
  c.light_pass_drop_share = r.get_or("light_pass_drop_share", c.light_pass_drop_share, {0.02, 1.0});
}

// detect.leds: the LED tool's blobs and their left/right matching.
void parse_detect_leds(const config::YamlReader& r, DetectConfig& c) {
  r.reject_unknown_keys({"threshold_dn", "min_area_px", "max_area_px", "max_aspect", "min_fill", "max_candidates",
                         "max_dy_px", "min_disparity_px", "max_disparity_px"});
  auto& d = c.leds;
  d.threshold_dn = r.get_or("threshold_dn", d.threshold_dn, {1, 254});
  d.min_area_px = r.get_or("min_area_px", d.min_area_px, {1, 100000});
  d.max_area_px = r.get_or("max_area_px", d.max_area_px, {1, 1000000});
  if (d.max_area_px < d.min_area_px) r.fail("max_area_px", "must not be below min_area_px");
  d.max_aspect = r.get_or("max_aspect", d.max_aspect, {1.0, 100.0});
  d.min_fill = r.get_or("min_fill", d.min_fill, {0.0, 1.0});
  d.max_candidates = r.get_or("max_candidates", d.max_candidates, {1, 10000});
  auto& m = c.led_match;
  m.max_dy_px = r.get_or("max_dy_px", m.max_dy_px, {0.1, 100.0});
  m.min_disparity_px = r.get_or("min_disparity_px", m.min_disparity_px, {0.0, 10000.0});
  m.max_disparity_px = r.get_or("max_disparity_px", m.max_disparity_px, {0.0, 10000.0});
  if (m.max_disparity_px <= m.min_disparity_px) r.fail("max_disparity_px", "must exceed min_disparity_px");
}

void parse_detect(const config::YamlReader& r, DetectConfig& c) {
  r.reject_unknown_keys({"pipe", "leds"});
  if (auto s = r.optional_section("pipe")) parse_detect_pipe(*s, c.pipe);
  if (auto s = r.optional_section("leds")) parse_detect_leds(*s, c);
}

void parse_model(const config::YamlReader& r, ModelConfig& m) {
  r.reject_unknown_keys({"path", "backup_path"});
  m.path = r.get_or<std::string>("path", m.path);
  if (m.path.empty()) r.fail("path", "expected a file path");
  m.backup_path = r.get_or<std::string>("backup_path", "");
}

void parse_robot(const config::YamlReader& r, RobotConfig& c) {
  r.reject_unknown_keys({"a3_m", "theta3_grab_deg", "limits"});
  c.geometry.a3_m = r.get_or("a3_m", c.geometry.a3_m, {0.1, 5.0});
  c.theta3_grab_rad = r.get_or("theta3_grab_deg", c.theta3_grab_rad / kDeg, {-360.0, 360.0}) * kDeg;
  if (auto l = r.optional_section("limits")) {
    l->reject_unknown_keys({"theta1_deg", "d2_m", "theta3_deg"});
    auto& lim = c.geometry.limits;
    auto pair = [&](const char* key, double& lo, double& hi, double unit) {
      if (!l->has(key)) return;
      const auto v = l->get_doubles(key, 2);
      if (!(v[0] < v[1])) l->fail(key, "expected [min, max] with min < max");
      lo = v[0] * unit;
      hi = v[1] * unit;
    };
    pair("theta1_deg", lim.theta1_min_rad, lim.theta1_max_rad, kDeg);
    pair("d2_m", lim.d2_min_m, lim.d2_max_m, 1.0);
    pair("theta3_deg", lim.theta3_min_rad, lim.theta3_max_rad, kDeg);
  }
}

void parse_filter(const config::YamlReader& r, FilterConfig& f) {
  r.reject_unknown_keys({"enabled", "accel_sigma_mps2", "meas_sigma_m", "initial_vel_sigma_mps", "gate_chi2",
                         "max_consecutive_outliers", "max_gap_s", "max_prediction_s", "lead_s",
                         "encoder_history"});
  auto& g = f.grab;
  f.enabled = r.get_or("enabled", f.enabled);
  g.accel_sigma_mps2 = r.get_or("accel_sigma_mps2", g.accel_sigma_mps2, {1e-4, 100.0});
  g.meas_sigma_m = r.get_or("meas_sigma_m", g.meas_sigma_m, {1e-5, 1.0});
  g.initial_vel_sigma_mps = r.get_or("initial_vel_sigma_mps", g.initial_vel_sigma_mps, {1e-4, 10.0});
  g.gate_chi2 = r.get_or("gate_chi2", g.gate_chi2, {1.0, 1e6});
  g.max_consecutive_outliers = r.get_or("max_consecutive_outliers", g.max_consecutive_outliers, {1, 1000});
  g.max_gap_s = r.get_or("max_gap_s", g.max_gap_s, {0.01, 60.0});
  g.max_prediction_s = r.get_or("max_prediction_s", g.max_prediction_s, {0.0, 2.0});
  f.lead_s = r.get_or("lead_s", f.lead_s, {0.0, 1.0});
  if (f.lead_s > g.max_prediction_s) r.fail("lead_s", "must not exceed max_prediction_s");
  if (auto e = r.optional_section("encoder_history")) {
    e->reject_unknown_keys({"capacity", "max_extrapolation_s", "max_gap_s", "latency_s"});
    f.encoders.capacity = e->get_or<unsigned long>("capacity", f.encoders.capacity, {2, 1e6});
    f.encoders.max_extrapolation_s = e->get_or("max_extrapolation_s", f.encoders.max_extrapolation_s, {0.0, 1.0});
    f.encoders.max_gap_s = e->get_or("max_gap_s", f.encoders.max_gap_s, {0.001, 10.0});
    f.encoder_clock.latency_s = e->get_or("latency_s", f.encoder_clock.latency_s, {0.0, 0.5});
  }
}

// A drift monitor's section: its window, and the degrade and recover levels
// under their own names (recover <= degrade, for the hysteresis).
void parse_drift(const config::YamlReader& e, vision::DriftMonitorConfig& m, const char* degrade_key,
                 const char* recover_key, double degrade_min, double level_max) {
  m.window = e.get_or<unsigned long>("window_frames", m.window, {1, 100000});
  m.min_samples = e.get_or<unsigned long>("min_frames", m.min_samples, {1, 100000});
  m.degrade = e.get_or(degrade_key, m.degrade, {degrade_min, level_max});
  m.recover = e.get_or(recover_key, m.recover, {0.0, level_max});
  if (m.min_samples > m.window) e.fail("min_frames", "must not exceed window_frames");
  if (m.recover > m.degrade) e.fail(recover_key, std::string("must not exceed ") + degrade_key + " (hysteresis)");
}

void parse_health(const config::YamlReader& r, HealthConfig& h) {
  r.reject_unknown_keys({"camera_timeout_s", "encoder_max_age_s", "watchdog_period_s", "on_degraded",
                         "processing_budget_s", "epipolar", "diameter", "taper", "scene", "marker"});
  if (r.has("on_degraded"))
    h.on_degraded = r.get_enum("on_degraded", {"warn", "stop"}) == "stop" ? DegradedPolicy::stop : DegradedPolicy::warn;
  h.processing_budget_s = r.get_or("processing_budget_s", h.processing_budget_s, {0.0001, 10.0});
  h.encoder_max_age_s = r.get_or("encoder_max_age_s", h.encoder_max_age_s, {0.01, 60.0});
  h.watchdog_period_s = r.get_or("watchdog_period_s", h.watchdog_period_s, {0.0, 600.0});
  if (auto e = r.optional_section("epipolar")) {
    e->reject_unknown_keys({"window_frames", "min_frames", "degrade_px", "recover_px", "ewma_alpha"});
    auto& m = h.epipolar;
    m.window_frames = e->get_or<unsigned long>("window_frames", m.window_frames, {1, 100000});
    m.min_frames = e->get_or<unsigned long>("min_frames", m.min_frames, {1, 100000});
    m.degrade_px = e->get_or("degrade_px", m.degrade_px, {0.01, 1000.0});
    m.recover_px = e->get_or("recover_px", m.recover_px, {0.0, 1000.0});
    m.ewma_alpha = e->get_or("ewma_alpha", m.ewma_alpha, {1e-4, 1.0});
    if (m.min_frames > m.window_frames) e->fail("min_frames", "must not exceed window_frames");
    if (m.recover_px > m.degrade_px) e->fail("recover_px", "must not exceed degrade_px (hysteresis)");
  }
  if (auto e = r.optional_section("scene")) {
    e->reject_unknown_keys({"enabled", "period_s", "window_checks", "min_checks", "degrade_px", "recover_px",
                            "band_half_width_px", "min_matches"});
    auto& c = h.scene;
    c.enabled = e->get_or("enabled", c.enabled);
    c.period_s = e->get_or("period_s", c.period_s, {0.01, 60.0});
    auto& m = c.monitor;
    m.window_frames = e->get_or<unsigned long>("window_checks", m.window_frames, {1, 10000});
    m.min_frames = e->get_or<unsigned long>("min_checks", m.min_frames, {1, 10000});
    m.degrade_px = e->get_or("degrade_px", m.degrade_px, {0.1, 1000.0});
    m.recover_px = e->get_or("recover_px", m.recover_px, {0.0, 1000.0});
    c.check.band_half_width_px = e->get_or("band_half_width_px", c.check.band_half_width_px, {2.0, 200.0});
    c.check.min_matches = e->get_or("min_matches", c.check.min_matches, {3, 10000});
    if (m.min_frames > m.window_frames) e->fail("min_checks", "must not exceed window_checks");
    if (m.recover_px > m.degrade_px) e->fail("recover_px", "must not exceed degrade_px (hysteresis)");
  }
  if (auto e = r.optional_section("diameter")) {
    e->reject_unknown_keys({"window_frames", "min_frames", "degrade", "recover"});
    parse_drift(*e, h.diameter, "degrade", "recover", 0.001, 0.5);
  }
  if (auto e = r.optional_section("taper")) {
    e->reject_unknown_keys({"window_frames", "min_frames", "degrade_per_m", "recover_per_m"});
    parse_drift(*e, h.taper, "degrade_per_m", "recover_per_m", 0.0005, 0.5);
  }
  if (auto e = r.optional_section("marker")) {
    e->reject_unknown_keys({"enabled", "offset_m", "search_radius_px", "min_contrast_dn", "window_frames", "min_frames",
                            "degrade_px", "recover_px"});
    auto& k = h.marker;
    k.enabled = e->get_or("enabled", k.enabled);
    if (e->has("offset_m")) {
      const auto o = e->get_doubles("offset_m", 3);
      for (double v : o)
        if (!(std::abs(v) <= 1.0)) e->fail("offset_m", "each of along, side, up must be within 1 m of the gripper point");
      k.offset = {o[0], o[1], o[2]};
    }
    k.finder.search_radius_px = e->get_or("search_radius_px", k.finder.search_radius_px, {2.0, 200.0});
    k.finder.min_contrast_dn = e->get_or<int>("min_contrast_dn", k.finder.min_contrast_dn, {5, 250});
    parse_drift(*e, k.drift, "degrade_px", "recover_px", 0.1, 1000.0);
  }
}

void parse_calibration(const config::YamlReader& r, CalibrationConfig& c) {
  r.reject_unknown_keys({"led_heights_m", "holdout_fraction", "target_frames", "max_frames", "min_fit_frames",
                         "max_mae_m", "samples_dir", "estimate_k2", "estimate_arm_sag", "encoder_fit_samples",
                         "max_pending_s", "reference"});
  auto& s = c.session;
  if (r.has("led_heights_m")) {
    const auto n = r.child("led_heights_m").node().size();
    if (n < 2 || n > 16) r.fail("led_heights_m", "expected a list of 2 to 16 heights");
    s.led_heights_m = r.get_doubles("led_heights_m", n);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = i + 1; j < n; ++j)
        if (std::abs(s.led_heights_m[i] - s.led_heights_m[j]) < 1e-3) r.fail("led_heights_m", "heights must differ");
  }
  s.holdout_fraction = r.get_or("holdout_fraction", s.holdout_fraction, {0.05, 0.9});
  s.target_frames = r.get_or("target_frames", s.target_frames, {1, 1e7});
  s.max_frames = r.get_or("max_frames", s.max_frames, {1, 1e7});
  s.min_fit_frames = r.get_or("min_fit_frames", s.min_fit_frames, {10, 1e7});
  s.max_mae_m = r.get_or("max_mae_m", s.max_mae_m, {1e-4, 10.0});
  if (s.min_fit_frames > s.max_frames) r.fail("min_fit_frames", "must not exceed max_frames");
  c.samples_dir = r.get_or<std::string>("samples_dir", c.samples_dir);
  c.estimate_k2 = r.get_or("estimate_k2", c.estimate_k2);
  c.estimate_arm_sag = r.get_or("estimate_arm_sag", c.estimate_arm_sag);
  c.encoder_fit_samples =
      static_cast<std::size_t>(r.get_or("encoder_fit_samples", static_cast<int>(c.encoder_fit_samples), {1, 20}));
  c.max_pending_s = r.get_or("max_pending_s", c.max_pending_s, {0.05, 5.0});
  if (auto ref = r.optional_child("reference")) {
    ref->reject_unknown_keys({"survey_file", "bound_m", "frames_per_pose", "pose_tolerance_m"});
    auto& f = c.reference;
    f.survey_file = ref->get_or<std::string>("survey_file", f.survey_file);
    if (!f.survey_file.empty()) {
      std::filesystem::path p(f.survey_file);
      if (p.is_relative()) p = std::filesystem::path(r.file()).parent_path() / p;
      f.survey_file = p.lexically_normal().string();
    }
    f.bound_m = ref->get_or("bound_m", f.bound_m, {0.001, 1.0});
    f.frames_per_pose = ref->get_or("frames_per_pose", f.frames_per_pose, {1, 1000});
    f.pose_tolerance_m = ref->get_or("pose_tolerance_m", f.pose_tolerance_m, {1e-4, 0.5});
  }
}

void parse_logging(const config::YamlReader& r, LoggingConfig& l) {
  r.reject_unknown_keys({"level", "repeat_interval_s"});
  if (r.has("level")) l.level = r.get_enum("level", {"trace", "debug", "info", "warn", "error"});
  l.repeat_interval_s = r.get_or("repeat_interval_s", l.repeat_interval_s, {0.0, 3600.0});
}

}  // namespace

ServiceConfig parse_service_config(const config::YamlReader& root) {
  root.reject_unknown_keys({"plc_contract", "modbus_tcp", "modbus_rtu", "can", "camera", "detect", "model", "robot",
                            "filter", "health", "calibration", "logging", "web"});
  ServiceConfig c;
  c.file = root.file();
  c.contract = plc::load_contract_config(root);
  if (auto s = root.optional_section("modbus_tcp")) c.fieldbus.tcp = drivers::modbus::load_tcp_server_config(*s);
  if (auto s = root.optional_section("modbus_rtu")) c.fieldbus.rtu = drivers::modbus::load_rtu_server_config(*s);
  if (auto s = root.optional_section("can")) c.fieldbus.can = drivers::can::load_can_bus_config(*s);
  if (auto s = root.optional_section("camera")) c.camera_source = drivers::camera::parse_camera_config(*s);
  if (auto s = root.optional_section("detect")) parse_detect(*s, c.detect);
  if (auto s = root.optional_section("health")) parse_camera(*s, c.camera);
  if (auto s = root.optional_section("model")) parse_model(*s, c.model);
  if (auto s = root.optional_section("robot")) parse_robot(*s, c.robot);
  if (auto s = root.optional_section("filter")) parse_filter(*s, c.filter);
  if (auto s = root.optional_section("health")) parse_health(*s, c.health);
  if (auto s = root.optional_section("calibration")) parse_calibration(*s, c.calibration);
  if (auto s = root.optional_section("logging")) parse_logging(*s, c.logging);
  if (auto s = root.optional_section("web")) c.web = web::load_web_config(*s);
  c.fieldbus.rtu.repeat_interval_s = c.logging.repeat_interval_s;
  c.detect.led_match.expected_leds = static_cast<int>(c.calibration.session.led_heights_m.size());
  if (c.model.backup_path.empty()) c.model.backup_path = c.model.path + ".bak";
  c.calibration.session.geometry = c.robot.geometry;
  return c;
}

ServiceConfig load_service_config(const std::string& file) {
  return parse_service_config(config::YamlReader::load_file(file));
}

}  // namespace tdh::service
