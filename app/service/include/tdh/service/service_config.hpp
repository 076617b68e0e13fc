#pragma once
// config/vision.yaml, read in one place: every section is parsed once into
// its struct (the fieldbus and camera sections by their drivers' parsers,
// called from here), and `tdh-vision run` and `link-test` both take their
// settings from this one struct.
//
//   plc_contract: register map and handshake timings (plc_interface)
//   modbus_tcp, modbus_rtu, can: the fieldbus transports (drivers)
//   camera:      the frame source (drivers/camera); absent: no camera
//   detect:      the pipe locator (detect.pipe) and the LED detector (detect.leds)
//   model:       where the active model lives and its backup
//   robot:       the TDH geometry for forward and inverse kinematics
//   filter:      grab-point Kalman filter and encoder history
//   health:      camera watchdog, epipolar, diameter and gripper-marker monitors, encoder
//                staleness, processing budget
//   calibration: the in-situ calibration session and where samples are saved
//   logging:     level and repeat rate limit
//   web:         the operator page and the image log (app/service/web); absent: no page
//
// Every key is optional (defaults below are the product's). An unknown key
// at any level, the top included, and a section given as a scalar or a list
// are errors naming the file and the dotted key, so a typo fails at start-up
// (exit 2) rather than running on built-in defaults.
#include "tdh/drivers/camera/source_config.hpp"
#include "tdh/drivers/can/can_config.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/contract_config.hpp"
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/detect_leds.hpp"
#include "tdh/vision/drift_monitor.hpp"
#include "tdh/vision/encoder_clock.hpp"
#include "tdh/vision/encoder_history.hpp"
#include "tdh/vision/gripper_marker.hpp"
#include "tdh/vision/epipolar_monitor.hpp"
#include "tdh/vision/kalman.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/pipe_locator.hpp"
#include "tdh/vision/stereo_consistency.hpp"
#include "tdh/web/web_service.hpp"

#include <optional>
#include <string>

namespace tdh::config {
class YamlReader;
}

namespace tdh::service {

struct CameraHealthConfig {
  // No frame pair for this long: camera-ok drops (< 100 ms). A lost source
  // is reopened by the camera driver (camera.reopen_interval_s), the one
  // reopen timer.
  double timeout_s = 0.08;
};

struct FieldbusConfig {
  drivers::modbus::TcpServerConfig tcp;
  drivers::modbus::RtuServerConfig rtu;
  drivers::can::CanBusConfig can;
};

struct DetectConfig {
  vision::PipeLocatorConfig pipe;
  vision::LedDetectorConfig leds;
  vision::LedMatchConfig led_match;  // expected_leds comes from calibration.led_heights_m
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

enum class DegradedPolicy { warn, stop };

// The scene's own epipolar check (vision/stereo_consistency.hpp): corners of
// the whole left image matched in the right one without the constraint; a
// camera tilted or rolled in its mount moves them off their epipolar lines.
// Run on a worker every period_s beside the pipe detection; a textureless
// scene gives no verdict (and so no vote), never a guess.
struct SceneCheckConfig {
  bool enabled = true;
  double period_s = 0.15;
  vision::EpipolarMonitorConfig monitor{.window_frames = 8, .min_frames = 4, .degrade_px = 2.0, .recover_px = 1.2,
                                        .ewma_alpha = 0.2};
  vision::StereoConsistencyConfig check;
};

struct HealthConfig {
  vision::EpipolarMonitorConfig epipolar;
  // The pipe's 3-D diameter over the configured one, per found pipe: a
  // camera panned in its mount changes the disparity, so the depth, so the
  // measured diameter (thesis 4.2.2); a drift of the window's median is a
  // degraded model. Relative units (0.04 = 4 %).
  SceneCheckConfig scene;
  vision::DriftMonitorConfig diameter{.window = 20, .min_samples = 10, .degrade = 0.04, .recover = 0.025};
  // The pipe's taper (its measured diameter's change along it, per metre),
  // per found pipe: 0 for a cylinder seen through a model that holds; a camera
  // rolled in its mount by a gives about a / baseline (vision/pipe_locator.hpp).
  vision::DriftMonitorConfig taper{.window = 20, .min_samples = 10, .degrade = 0.010, .recover = 0.006};
  // The gripper marker (vision/gripper_marker.hpp): the LED on the gripper
  // found near where forward kinematics and the model put it, on the pipe
  // frames where it is predicted in view (thesis 2.2.1, 6.2.1). A camera
  // turned in its mount moves its image by about f * angle (tilt, pan); the
  // window's median of each camera's offset (px) over `degrade` is a
  // degraded model.
  struct Marker {
    bool enabled = true;
    vision::MarkerOffset offset;         // along the arm, sideways, up (m)
    vision::MarkerFinderConfig finder;   // search_radius_px, min_contrast_dn
    vision::DriftMonitorConfig drift{.window = 10, .min_samples = 6, .degrade = 3.0, .recover = 2.0};
  } marker;
  // What model_degraded does to the results: warn keeps publishing them
  // (the PLC decides), stop clears results_valid until the model is healthy
  // again or a new one is installed.
  DegradedPolicy on_degraded = DegradedPolicy::stop;
  // A frame whose processing (frame ready to snapshot) takes longer than
  // this is an overrun: its result is not published as valid and the fault
  // PROCESSING_OVERRUN is set until a frame is processed within the budget.
  double processing_budget_s = 0.1;
  double encoder_max_age_s = 0.25;  // newest encoder sample older than this: encoder stale
  double watchdog_period_s = 0.0;   // systemd watchdog pings; 0: half of WatchdogSec from the environment
};

// The surveyed reference step (CALIB_REFERENCE, thesis 6.2.2): the
// reference poses' surveyed LED positions, and how the box records them.
struct ReferenceConfig {
  // The survey: tdh-calib's reference CSV (the samples schema plus d2 and
  // theta3; x0,y0,z0 as surveyed, one row per LED; a pose is the rows with
  // the same joints, numbered 1, 2, ... in the file's order; the pixel
  // columns are not used). Relative to the config file; empty: no survey,
  // CALIB_REFERENCE is refused. Read at start: a bad file stops the start
  // with its name and line.
  std::string survey_file;
  // A reference point whose triangulation is farther than this from its
  // survey is a wrong survey (a typo), and the reference is refused.
  double bound_m = 0.010;
  int frames_per_pose = 8;           // frames with every LED found, at rest, per pose (pixels: their median)
  double pose_tolerance_m = 0.005;   // the encoders at a pose vs the survey file's joints: d2, and a3 x each angle
};

struct CalibrationConfig {
  vision::CalibrationSessionConfig session;
  ReferenceConfig reference;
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
  plc::ContractConfig contract;
  FieldbusConfig fieldbus;
  std::optional<drivers::camera::CameraConfig> camera_source;  // absent: the service runs without a camera
  DetectConfig detect;
  CameraHealthConfig camera;
  ModelConfig model;
  RobotConfig robot;
  FilterConfig filter;
  HealthConfig health;
  CalibrationConfig calibration;
  LoggingConfig logging;
  std::optional<web::WebConfig> web;  // absent: no page, no image log
};

// Reads every section of an already loaded vision.yaml. Throws
// config::ConfigError naming the file and the dotted key.
ServiceConfig parse_service_config(const config::YamlReader& root);
ServiceConfig load_service_config(const std::string& file);

}  // namespace tdh::service
