#pragma once
// What the loop needs from a stereo camera and from the pipe locator, as two
// small interfaces; adapters (src/loop/adapters.cpp) implement them on the
// camera drivers and on vision's detection code. Keeping the loop on these
// lets the tests drive it frame by frame.
#include "tdh/vision/frames.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>

namespace tdh::config {
class YamlReader;
}

namespace tdh::service {

struct StereoFrame {
  cv::Mat left;              // 8-bit mono
  cv::Mat right;
  double capture_time_s = 0; // steady clock (CLOCK_MONOTONIC), the capture instant
  std::uint64_t id = 0;
};

enum class FrameStatus : std::uint8_t { ok = 0, timeout, lost };

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual bool open() = 0;  // false: not (yet) available; retried
  // Waits up to timeout_s for the next pair.
  virtual FrameStatus next(StereoFrame& out, double timeout_s) = 0;
  virtual void close() = 0;
  virtual std::string describe() const = 0;
  // Which camera of the pair is missing when status is lost (both by default).
  virtual bool left_ok() const { return true; }
  virtual bool right_ok() const { return true; }
};

// Opens the source the `camera` section of vision.yaml names.
std::unique_ptr<FrameSource> open_frame_source(const config::YamlReader& camera_section);

// The pipe in one frame pair: its axis and grab point in {0}, with theta1
// at the capture time and the gripper plane z0 = h0 (thesis 4.3, 4.4).
struct PipeObservation {
  bool found = false;
  vision::Vec3 grab_point_m = vision::Vec3::Zero();  // {0}
  vision::Vec3 axis_dir = vision::Vec3::UnitZ();      // unit, {0}
  int stereo_points = 0;
  double fit_rms_m = 0.0;
  double quality = 0.0;               // 0..1
  double epipolar_residual_px = NAN;  // for the health monitor; NaN when the locator gives none
  std::string why;                    // when not found
};

class PipeLocator {
 public:
  virtual ~PipeLocator() = default;
  virtual void set_model(const vision::StereoModel& model) = 0;
  virtual PipeObservation locate(const cv::Mat& left, const cv::Mat& right, double theta1_rad,
                                 double plane_height_m) = 0;
};
std::unique_ptr<PipeLocator> make_pipe_locator(const config::YamlReader& root);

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
std::unique_ptr<LedLocator> make_led_locator(const config::YamlReader& root);

}  // namespace tdh::service
