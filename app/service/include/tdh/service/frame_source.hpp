#pragma once
// What the runner needs from a stereo camera and from the detectors, as small
// interfaces; adapters implement them on the camera drivers
// (src/runner/frame_source_camera.cpp) and on vision's detection code
// (src/loop/pipe_locator.cpp, led_locator.cpp). Their results are the
// plain data the cycle (cycle.hpp) takes in.
#include "tdh/config/model_file.hpp"
#include "tdh/vision/detect_leds.hpp"
#include "tdh/vision/frames.hpp"
#include "tdh/vision/pipe_locator.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tdh::drivers::camera {
struct CameraConfig;
}

namespace tdh::service {

struct StereoFrame {
  cv::Mat left;              // 8-bit mono
  cv::Mat right;
  double capture_time_s = 0; // the box's clock (drivers::monotonic_s), the capture instant
  std::uint64_t id = 0;
  // Whether each camera delivered its image of this pair (the driver's
  // per-camera valid flag); a failed camera's image is black.
  bool left_ok = true, right_ok = true;
  // The two cameras by serial number (GigE Vision; empty for sources that
  // have none), checked against those the model was calibrated with.
  config::CameraSerials cameras;
  // The driver's counts of dropped images since start (GigE Vision).
  std::optional<std::uint64_t> images_unpaired, images_incomplete;
  // The exposure time (us) and gain (dB) each camera took its image with
  // (GigE Vision, read back from the cameras; 0 when unknown).
  double exposure_us[2] = {0.0, 0.0}, gain_db[2] = {0.0, 0.0};
};

enum class FrameStatus : std::uint8_t { ok = 0, timeout };

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Starts the source; one that is not there yet is retried by the driver
  // (camera.reopen_interval_s, the one reopen timer), never by the loop.
  virtual void open() = 0;
  // Waits up to timeout_s for the next pair: ok, or timeout (no pair; the
  // source may be down and reopening).
  virtual FrameStatus next(StereoFrame& out, double timeout_s) = 0;
  virtual void close() = 0;
  virtual std::string describe() const = 0;
  // Both cameras' exposure time and gain (the auto-exposure); returns the
  // error, empty when done.
  virtual std::string set_exposure(double exposure_us, double gain_db) {
    (void)exposure_us;
    (void)gain_db;
    return describe() + ": has no exposure control";
  }
};

// The source the `camera` section of vision.yaml describes.
std::unique_ptr<FrameSource> make_frame_source(const drivers::camera::CameraConfig& cfg);

// The pipe in one frame pair: its axis and grab point in {0}, with theta1
// at the capture time and the gripper plane z0 = h0 (thesis 4.3, 4.4).
struct PipeObservation {
  bool found = false;
  vision::Vec3 grab_point_m = vision::Vec3::Zero();  // {0}
  vision::Vec3 axis_dir = vision::Vec3::UnitZ();      // unit, {0}
  int stereo_points = 0;
  double fit_rms_m = 0.0;
  double quality = 0.0;               // 0..1
  double diameter_m = 0.0;            // the pipe's diameter from its band widths and the fitted depth
  double taper_per_m = NAN;           // its change along the axis per metre (vision::PipeResult::taper_per_m)
  double epipolar_residual_px = NAN;  // for the health monitor; NaN when the locator gives none
  float contrast_dn = -1.0f;          // the pipe (or clearest band) against the deck beside it; -1: not measured
  // Each camera's exposure state (left, right), when the images were read.
  std::optional<std::array<vision::ExposureState, 2>> exposure;
  // The 3-D diameter of the pipe the locator measured, the job's or another
  // size (wrong_diameter), NaN when none was measured.
  double measured_diameter_m = NAN;
  std::string why;                    // when not found
  bool weak = false;                  // not found: an axis too weakly supported (vision::PipeStatus::low_confidence)
  // For the operator's view only (the loop does not read them): the band
  // edges the detector measured in each image, when it fitted an axis
  // (also when it then refused it), and the stands it saw beside the
  // workspace (vision::PipeResult::band_edges, stands_m).
  std::array<std::vector<vision::Vec2>, 2> edges_left, edges_right;  // the first (smaller x) and second edge
  std::vector<vision::Vec3> stands_m;
};

class PipeLocator {
 public:
  virtual ~PipeLocator() = default;
  virtual void set_model(const vision::StereoModel& model) = 0;
  virtual PipeObservation locate(const cv::Mat& left, const cv::Mat& right, double theta1_rad,
                                 double plane_height_m) = 0;
};
// `cfg` with its pipe_diameter_m (detect.pipe.diameter_m, or the PLC's
// pipe_diameter register: the runner builds a new locator for it on a worker).
std::unique_ptr<PipeLocator> make_pipe_locator(const vision::PipeLocatorConfig& cfg);

// The LED tool in one frame pair: matched pairs top to bottom.
struct LedObservation {
  bool ok = false;
  std::vector<vision::Vec2> left_px, right_px;
  std::string why;
};
class LedLocator {
 public:
  virtual ~LedLocator() = default;
  virtual LedObservation locate(const cv::Mat& left, const cv::Mat& right, int expected_leds) = 0;
};
std::unique_ptr<LedLocator> make_led_locator(const vision::LedDetectorConfig& detect,
                                             const vision::LedMatchConfig& match);

}  // namespace tdh::service
