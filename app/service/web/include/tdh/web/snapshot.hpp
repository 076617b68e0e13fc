#pragma once
// What the service publishes for its web page: plain data, copied or shared
// once per loop pass by the runner and never written again. The web threads
// read only these and the register image, so nothing they do (a slow
// browser, a JPEG to encode) reaches the loop.
#include "tdh/vision/stereo_model.hpp"
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/frames.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tdh::web {

// One frame pair for the page with what the loop found in it. The images
// are the runner's own copies (the camera reuses its buffers).
struct WebFrame {
  std::uint64_t id = 0;
  double capture_time_s = 0.0;  // steady clock
  cv::Mat left, right;          // 8-bit mono
  // Both in one buffer, left above right, when they have the same width and
  // type (left and right are then views of it): the page's one JPEG of the
  // pair is encoded from it without another copy. Empty otherwise.
  cv::Mat pair;
  double theta1_rad = 0.0;      // torso at the capture instant
  bool joints_ok = false;
  bool calibrating = false;
  // Pipe mode
  bool pipe_found = false;
  std::string why;              // when not found
  vision::Vec3 grab_m = vision::Vec3::Zero();  // {0}, before the filter
  vision::Vec3 axis_dir = vision::Vec3::UnitZ();
  double quality = 0.0;
  double epipolar_px = NAN;
  // The band edges the detector measured (first and second edge per image)
  // and the stands it saw beside the workspace ({0}, on the gripper plane).
  std::array<std::vector<vision::Vec2>, 2> edges_left, edges_right;
  std::vector<vision::Vec3> stands_m;
  // The gripper marker found in both images (health.marker): the pair whose
  // epipolar residual the page draws in pipe mode.
  bool marker_ok = false;
  vision::Vec2 marker_left_px = vision::Vec2::Zero(), marker_right_px = vision::Vec2::Zero();
  // Calibration mode: matched LED pairs, top to bottom
  std::vector<vision::Vec2> leds_left_px, leds_right_px;
  int leds_expected = 0;
};

// Latency histogram buckets (upper bounds, seconds) shared by /metrics and
// the trends.
inline constexpr std::array<double, 10> kLatencyBuckets{0.0005, 0.001, 0.002, 0.005, 0.01,
                                                        0.02,   0.05,  0.1,   0.2,   0.5};
struct Histogram {
  std::array<std::uint64_t, kLatencyBuckets.size() + 1> counts{};  // last: above every bound
  double sum_s = 0.0;
  std::uint64_t count = 0;
  void add(double v_s) {
    std::size_t i = 0;
    while (i < kLatencyBuckets.size() && v_s > kLatencyBuckets[i]) ++i;
    ++counts[i];
    sum_s += v_s;
    ++count;
  }
};

// Running totals since start, kept by the runner (monotonic: the web side
// takes differences for rates and trends).
struct LoopCounters {
  std::uint64_t frames = 0;         // frame pairs processed
  std::uint64_t results = 0;        // valid grab points published
  std::uint64_t no_pipe = 0;        // pipe mode, not found (any reason)
  std::uint64_t low_confidence = 0; // ... of them low confidence
  std::uint64_t calibration_frames = 0;
  std::uint64_t calibration_frames_rejected = 0;  // LEDs not all found or matched
  std::array<std::uint64_t, 16> fault_entries{};  // times the fault code became this value
  Histogram ready_to_snapshot;      // frame ready to snapshot published
  Histogram capture_to_snapshot;
  double epipolar_sum_px = 0.0;
  std::uint64_t epipolar_n = 0;
  double confidence_sum = 0.0;
  std::uint64_t confidence_n = 0;
};

struct CalibrationFigures {
  bool valid = false;
  int holdout_points = 0;
  double mae_m = NAN, max_m = NAN, rms_m = NAN;
};

// The last calibration's accuracy test sample by sample (the page's error
// map), shared by every snapshot until the next outcome.
struct CalibrationErrorMap {
  std::uint64_t id = 0;     // changes with every outcome
  std::string method;       // of the model tested
  bool accepted_model = false;  // false: the outcome failed (its model was not installed)
  std::vector<vision::HeldOutError> points;
};

// A stand the detector saw beside the workspace, remembered over frames
// (the top view's racked stands): where it crosses the gripper plane in {0}.
struct StandSeen {
  vision::Vec2 xy_m = vision::Vec2::Zero();  // running mean of the sightings
  long sightings = 0;
  double last_s = 0.0;  // steady clock of the last sighting
};

struct WebSnapshot {
  std::uint64_t seq = 0;
  double time_s = 0.0;        // steady clock of the publish
  double start_time_s = 0.0;  // service start
  int fault_code = 0;
  LoopCounters counters;
  std::shared_ptr<const WebFrame> frame;  // the newest frame given to the page (may be older than the snapshot)
  std::shared_ptr<const vision::StereoModel> model;  // the active model, or null
  std::string calibration_state;  // idle, collecting, solving, completed, failed, accepted, rejected, aborted
  double calibration_percent = 0.0;
  long calibration_frames = 0;
  long calibration_samples = 0;
  CalibrationFigures last_calibration;  // the session's outcome, when there is one
  CalibrationFigures active_model;      // the active model's own held-out figures
  std::shared_ptr<const CalibrationErrorMap> error_map;  // of the last outcome since start, or null
  std::shared_ptr<const std::vector<StandSeen>> stands;  // seen often enough lately (the runner decides)
  std::string last_calibration_message;
  double epipolar_median_px = NAN;
  bool model_degraded = false;
};

}  // namespace tdh::web
