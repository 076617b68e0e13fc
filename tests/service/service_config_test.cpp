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

std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

// A section given as a value or a list where a mapping belongs, and an
// unknown key at the top, each stop the service with the file and the key
// (each of these used to start silently on the built-in defaults).
TEST(ServiceConfig, NonMappingSectionsAndUnknownTopLevelKeysAreErrors) {
  EXPECT_EQ(error_of("modbus_rtu: true\n"), "vision.yaml: modbus_rtu: expected a mapping of keys, got 'true'");
  EXPECT_EQ(error_of("logging: debug\n"), "vision.yaml: logging: expected a mapping of keys, got 'debug'");
  EXPECT_EQ(error_of("health: [1, 2]\n"), "vision.yaml: health: expected a mapping of keys, got a list");
  EXPECT_EQ(error_of("modbus_tpc: {port: 16301}\n"), "vision.yaml: modbus_tpc: unknown key");
  EXPECT_EQ(error_of("health: {epipolar: 3}\n"), "vision.yaml: health.epipolar: expected a mapping of keys, got '3'");
  EXPECT_EQ(error_of("robot: {limits: [1]}\n"), "vision.yaml: robot.limits: expected a mapping of keys, got a list");
  EXPECT_EQ(error_of("camera: {source: shm, shm: 5}\n"), "vision.yaml: camera.shm: expected a mapping of keys");
  EXPECT_EQ(error_of("plc_contract: {handshake: x}\n"), "vision.yaml: plc_contract.handshake: expected a mapping of keys");
  EXPECT_EQ(error_of("detect: {pipe: {diameter: 0.07}}\n"), "vision.yaml: detect.pipe.diameter: unknown key");
  EXPECT_EQ(error_of("can: [can0]\n"), "vision.yaml: can: expected a mapping of keys, got a list");
  // The one camera reopen timer is camera.reopen_interval_s.
  EXPECT_EQ(error_of("health: {camera_reopen_s: 0.5}\n"), "vision.yaml: health.camera_reopen_s: unknown key");
}

TEST(ServiceConfig, EverySectionOfTheShippedFileIsRead) {
  const ServiceConfig c = load_service_config(std::string(TDH_SOURCE_DIR) + "/config/vision.yaml");
  EXPECT_TRUE(c.fieldbus.tcp.enabled);
  EXPECT_EQ(c.fieldbus.tcp.port, 1502);
  EXPECT_FALSE(c.fieldbus.rtu.enabled);
  EXPECT_FALSE(c.fieldbus.can.enabled);
  ASSERT_TRUE(c.camera_source.has_value());
  EXPECT_EQ(c.camera_source->reopen_interval.count(), 500);
  EXPECT_NE(c.contract.register_map_path.find("config/register_map.yaml"), std::string::npos);
  // The shipped detect section states the detectors' defaults.
  const vision::PipeLocatorConfig pipe_defaults;
  EXPECT_DOUBLE_EQ(c.detect.pipe.pipe_diameter_m, pipe_defaults.pipe_diameter_m);
  EXPECT_NEAR(c.detect.pipe.max_tilt_rad, pipe_defaults.max_tilt_rad, 1e-5);
  EXPECT_EQ(c.detect.pipe.workspace_y0_m, pipe_defaults.workspace_y0_m);
  EXPECT_EQ(c.detect.leds.threshold_dn, vision::LedDetectorConfig{}.threshold_dn);
  EXPECT_EQ(c.detect.led_match.expected_leds, 4);
  EXPECT_EQ(c.health.on_degraded, DegradedPolicy::stop);
  EXPECT_DOUBLE_EQ(c.health.processing_budget_s, 0.1);
}

TEST(ServiceConfig, DetectSectionsReachTheLocators) {
  const ServiceConfig c = parse(R"(
detect:
  pipe: {diameter_m: 0.089, workspace_x0_m: [-0.3, 0.3], max_tilt_deg: 10, min_contrast_dn: 20, light_pass_drop_share: 0.2,
         max_width_spread: 0.04}
  leds: {threshold_dn: 180, max_dy_px: 4}
calibration: {led_heights_m: [0.1, 0.2, 0.3]}
health: {on_degraded: warn, processing_budget_s: 0.05}
)");
  EXPECT_DOUBLE_EQ(c.detect.pipe.pipe_diameter_m, 0.089);
  EXPECT_DOUBLE_EQ(c.detect.pipe.workspace_x0_m[0], -0.3);
  EXPECT_NEAR(c.detect.pipe.max_tilt_rad, 10.0 * M_PI / 180.0, 1e-12);
  EXPECT_EQ(c.detect.pipe.scan.min_contrast_dn, 20);
  EXPECT_DOUBLE_EQ(c.detect.pipe.light_pass_drop_share, 0.2);
  EXPECT_DOUBLE_EQ(c.detect.pipe.max_width_spread, 0.04);
  EXPECT_EQ(c.detect.leds.threshold_dn, 180);
  EXPECT_DOUBLE_EQ(c.detect.led_match.max_dy_px, 4.0);
  EXPECT_EQ(c.detect.led_match.expected_leds, 3);
  EXPECT_EQ(c.health.on_degraded, DegradedPolicy::warn);  // the default is stop
  EXPECT_NE(error_of("detect: {pipe: {workspace_x0_m: [0.3, -0.3]}}\n").find("detect.pipe.workspace_x0_m"),
            std::string::npos);
  EXPECT_NE(error_of("health: {on_degraded: ignore}\n").find("health.on_degraded"), std::string::npos);
  EXPECT_NE(error_of("detect: {pipe: {light_pass_drop_share: 0}}\n").find("detect.pipe.light_pass_drop_share"),
            std::string::npos);
  EXPECT_NE(error_of("detect: {pipe: {max_width_spread: -0.01}}\n").find("detect.pipe.max_width_spread"),
            std::string::npos);
}

}  // namespace
}  // namespace tdh::service
