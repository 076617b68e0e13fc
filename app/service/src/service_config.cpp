#include "tdh/service/service_config.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <cmath>

namespace tdh::service {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The `camera` section itself belongs to drivers/camera (source_config.hpp);
// the service's camera watchdog lives in `health`.
void parse_camera(const config::YamlReader& r, CameraHealthConfig& c) {
  c.timeout_s = r.get_or("camera_timeout_s", c.timeout_s, {0.005, 10.0});
  c.reconnect_period_s = r.get_or("camera_reopen_s", c.reconnect_period_s, {0.01, 60.0});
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
  if (auto l = r.optional_child("limits")) {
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
  if (auto e = r.optional_child("encoder_history")) {
    e->reject_unknown_keys({"capacity", "max_extrapolation_s", "max_gap_s", "latency_s"});
    f.encoders.capacity = e->get_or<unsigned long>("capacity", f.encoders.capacity, {2, 1e6});
    f.encoders.max_extrapolation_s = e->get_or("max_extrapolation_s", f.encoders.max_extrapolation_s, {0.0, 1.0});
    f.encoders.max_gap_s = e->get_or("max_gap_s", f.encoders.max_gap_s, {0.001, 10.0});
    f.encoder_clock.latency_s = e->get_or("latency_s", f.encoder_clock.latency_s, {0.0, 0.5});
  }
}

void parse_health(const config::YamlReader& r, HealthConfig& h) {
  r.reject_unknown_keys({"camera_timeout_s", "camera_reopen_s", "encoder_max_age_s", "watchdog_period_s", "epipolar"});
  h.encoder_max_age_s = r.get_or("encoder_max_age_s", h.encoder_max_age_s, {0.01, 60.0});
  h.watchdog_period_s = r.get_or("watchdog_period_s", h.watchdog_period_s, {0.0, 600.0});
  if (auto e = r.optional_child("epipolar")) {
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
}

void parse_calibration(const config::YamlReader& r, CalibrationConfig& c) {
  r.reject_unknown_keys({"led_heights_m", "holdout_fraction", "target_frames", "max_frames", "min_fit_frames",
                         "max_mae_m", "samples_dir", "estimate_k2", "estimate_arm_sag", "encoder_fit_samples",
                         "max_pending_s"});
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
}

void parse_logging(const config::YamlReader& r, LoggingConfig& l) {
  r.reject_unknown_keys({"level", "repeat_interval_s"});
  if (r.has("level")) l.level = r.get_enum("level", {"trace", "debug", "info", "warn", "error"});
  l.repeat_interval_s = r.get_or("repeat_interval_s", l.repeat_interval_s, {0.0, 3600.0});
}

}  // namespace

ServiceConfig parse_service_config(const config::YamlReader& root) {
  ServiceConfig c;
  c.file = root.file();
  if (auto s = root.optional_child("health")) parse_camera(*s, c.camera);
  if (auto s = root.optional_child("model")) parse_model(*s, c.model);
  if (auto s = root.optional_child("robot")) parse_robot(*s, c.robot);
  if (auto s = root.optional_child("filter")) parse_filter(*s, c.filter);
  if (auto s = root.optional_child("health")) parse_health(*s, c.health);
  if (auto s = root.optional_child("calibration")) parse_calibration(*s, c.calibration);
  if (auto s = root.optional_child("logging")) parse_logging(*s, c.logging);
  if (c.model.backup_path.empty()) c.model.backup_path = c.model.path + ".bak";
  c.calibration.session.geometry = c.robot.geometry;
  return c;
}

ServiceConfig load_service_config(const std::string& file) {
  return parse_service_config(config::YamlReader::load_file(file));
}

}  // namespace tdh::service
