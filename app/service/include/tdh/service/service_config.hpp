#pragma once
// The service's own sections of config/vision.yaml, parsed and validated in
// one place (the fieldbus sections belong to plc_interface and drivers and
// are read by them from the same file):
//
//   camera:      the frame source (read by drivers/camera, not here)
//   model:       where the active model lives and its backup
//   robot:       the TDH geometry for forward and inverse kinematics
//   filter:      grab-point Kalman filter and encoder history
//   health:      camera watchdog (camera_timeout_s, camera_reopen_s), epipolar monitor, encoder staleness
//   calibration: the in-situ calibration session and where samples are saved
//   logging:     level and repeat rate limit
//
// Every key is optional (defaults below are the product's); unknown keys are
// errors, so a typo fails at start-up rather than being silently ignored.
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/encoder_clock.hpp"
#include "tdh/vision/encoder_history.hpp"
#include "tdh/vision/epipolar_monitor.hpp"
#include "tdh/vision/kalman.hpp"
#include "tdh/vision/kinematics.hpp"

#include <optional>
#include <string>

namespace tdh::config {
class YamlReader;
}

namespace tdh::service {

struct CameraHealthConfig {
  double timeout_s = 0.08;           // no frame pair for this long: camera-ok drops (< 100 ms)
  double reconnect_period_s = 0.5;   // between attempts to create the source when it cannot be built
};

struct ModelConfig {
  std::string path = "/var/lib/tdh-vision/model.yaml";  // the active model; may be absent
  std::string backup_path;                              // default: path + ".bak"
};

struct RobotConfig {
  vision::TdhGeometry geometry;
  double theta3_grab_rad = -1.5707963267948966;  // the fixed third joint used by IK (DESIGN.md 4)
};

struct FilterConfig {
  bool enabled = true;
  vision::GrabFilterConfig grab;
  // Set-points are predicted to publish time + lead_s: the time the PLC's
  // motion controller acts on them (its poll period plus a scan, on average).
  double lead_s = 0.04;
  vision::EncoderHistoryConfig encoders;
  // Encoder writes are stamped by the PLC's scan line, not by their arrival
  // (encoder_clock.hpp); latency_s is the encoders' own (commissioning).
  vision::EncoderClockConfig encoder_clock;
};

struct HealthConfig {
  vision::EpipolarMonitorConfig epipolar;
  double encoder_max_age_s = 0.25;  // newest encoder sample older than this: encoder stale
  double watchdog_period_s = 0.0;   // systemd watchdog pings; 0: half of WatchdogSec from the environment
};

struct CalibrationConfig {
  vision::CalibrationSessionConfig session;
  std::string samples_dir = "/var/lib/tdh-vision/calibration";  // raw samples CSV (tdh-calib schema)
  bool estimate_k2 = true;
  // Arm sag estimated with the cameras (thesis 6.1.5), linear in the
  // retraction and zero at the d2 joint limit (full extension).
  bool estimate_arm_sag = true;
  // A calibration frame waits for the encoder samples after its capture time
  // and takes its joints from a line through this many samples either side
  // (encoder_history.hpp, fitted_at): interpolated, never extrapolated, with
  // the encoders' timing jitter averaged. 1: the two neighbours only.
  std::size_t encoder_fit_samples = 3;
  double max_pending_s = 0.5;  // a frame still without its samples after this is dropped
};

struct LoggingConfig {
  std::string level = "info";        // trace, debug, info, warn, error
  double repeat_interval_s = 10.0;   // a repeated condition is logged at most this often
};

struct ServiceConfig {
  std::string file;  // the config file, for messages
  CameraHealthConfig camera;
  ModelConfig model;
  RobotConfig robot;
  FilterConfig filter;
  HealthConfig health;
  CalibrationConfig calibration;
  LoggingConfig logging;
};

// Reads the service sections of an already loaded vision.yaml. Throws
// config::ConfigError naming the file and the dotted key.
ServiceConfig parse_service_config(const config::YamlReader& root);
ServiceConfig load_service_config(const std::string& file);

}  // namespace tdh::service
