#include "tdh/service/service_config.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <gtest/gtest.h>

namespace tdh::service {
namespace {

ServiceConfig parse(const std::string& text) {
  return parse_service_config(config::YamlReader::load_string(text, "vision.yaml"));
}

TEST(ServiceConfig, DefaultsWhenSectionsAreAbsent) {
  const ServiceConfig c = parse("modbus_tcp: {port: 1502}\n");
  EXPECT_EQ(c.model.path, "/var/lib/tdh-vision/model.yaml");
  EXPECT_EQ(c.model.backup_path, "/var/lib/tdh-vision/model.yaml.bak");
  EXPECT_LT(c.camera.timeout_s, 0.1);  // camera-ok drops within 100 ms
  EXPECT_EQ(c.calibration.session.led_heights_m.size(), 4u);
}

TEST(ServiceConfig, ReadsEverySection) {
  const ServiceConfig c = parse(R"(
camera: {source: shm}
model: {path: /tmp/m.yaml}
robot: {a3_m: 1.2, theta3_grab_deg: -80, limits: {d2_m: [0.2, 1.5]}}
filter: {lead_s: 0.03, meas_sigma_m: 0.004, encoder_history: {capacity: 64}}
health: {camera_timeout_s: 0.05, epipolar: {degrade_px: 3.0, recover_px: 2.0}}
calibration: {led_heights_m: [0.1, 0.2, 0.3], target_frames: 900, samples_dir: /tmp/s, encoder_fit_samples: 2,
              max_pending_s: 0.3}
logging: {level: debug, repeat_interval_s: 5}
)");
  EXPECT_DOUBLE_EQ(c.camera.timeout_s, 0.05);
  EXPECT_EQ(c.model.backup_path, "/tmp/m.yaml.bak");
  EXPECT_DOUBLE_EQ(c.robot.geometry.a3_m, 1.2);
  EXPECT_NEAR(c.robot.theta3_grab_rad, -80.0 * M_PI / 180.0, 1e-12);
  EXPECT_DOUBLE_EQ(c.robot.geometry.limits.d2_max_m, 1.5);
  EXPECT_DOUBLE_EQ(c.calibration.session.geometry.a3_m, 1.2);  // the session's FK uses the same robot
  EXPECT_DOUBLE_EQ(c.filter.lead_s, 0.03);
  EXPECT_EQ(c.filter.encoders.capacity, 64u);
  EXPECT_DOUBLE_EQ(c.health.epipolar.degrade_px, 3.0);
  EXPECT_EQ(c.calibration.session.led_heights_m.size(), 3u);
  EXPECT_EQ(c.calibration.session.target_frames, 900);
  EXPECT_EQ(c.calibration.encoder_fit_samples, 2u);
  EXPECT_DOUBLE_EQ(c.calibration.max_pending_s, 0.3);
  EXPECT_EQ(c.logging.level, "debug");
}

TEST(ServiceConfig, ErrorsNameTheFileAndTheKey) {
  auto message = [](const std::string& text) {
    try {
      parse(text);
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("filter: {lead_s: 0.5}\n").find("vision.yaml: filter.lead_s"), std::string::npos);
  EXPECT_NE(message("filter: {leads: 0.5}\n").find("filter.leads: unknown key"), std::string::npos);
  EXPECT_NE(message("health: {epipolar: {degrade_px: 1, recover_px: 2}}\n").find("health.epipolar.recover_px"),
            std::string::npos);
  EXPECT_NE(message("logging: {level: loud}\n").find("logging.level"), std::string::npos);
  EXPECT_NE(message("calibration: {led_heights_m: [0.1, 0.1]}\n").find("calibration.led_heights_m"),
            std::string::npos);
  EXPECT_NE(message("health: {camera_timeout_s: 0}\n").find("health.camera_timeout_s"), std::string::npos);
  EXPECT_NE(message("calibration: {encoder_fit_samples: 0}\n").find("calibration.encoder_fit_samples"),
            std::string::npos);
  EXPECT_NE(message("calibration: {encoder_fit_samples: 2.5}\n").find("calibration.encoder_fit_samples"),
            std::string::npos);
}

}  // namespace
}  // namespace tdh::service
