#pragma once
// LED detection for the in-situ calibration (thesis 3.6.2): bright spots of
// the calibration tool on its dark plate. Threshold, connected components
// (8-connected), intensity-weighted sub-pixel centroids, size and shape
// checks; then stereo correspondence by the epipolar band (|y_l - y_r| is
// small for this rig, thesis 4.2.2) and by the LEDs' order on the vertical
// bar. An ambiguous set is rejected, never guessed.
#include "tdh/vision/frames.hpp"

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace tdh::vision {

struct LedDetectorConfig {
  int threshold_dn = 200;      // a pixel above this belongs to an LED candidate
  int min_area_px = 3;         // smaller: hot pixel or noise
  int max_area_px = 600;       // larger: reflection, sky, overexposure
  double max_aspect = 2.5;     // bounding box long side / short side
  double min_fill = 0.35;      // component area / bounding box area
  int max_candidates = 64;     // more bright components than this: not an LED tool, refuse the frame
};

struct LedBlob {
  Vec2 centre_px;     // intensity-weighted centroid, observed (distorted) pixels
  int area_px = 0;    // pixels above the threshold
  int peak_dn = 0;
};

struct LedDetection {
  std::vector<LedBlob> blobs;  // accepted blobs, top to bottom (increasing y)
  int rejected_shape = 0;      // components refused by the size/shape checks
  bool overflow = false;       // more than max_candidates components: blobs is empty
};

// Reusable working memory for detect_leds (a visited mask, cleared sparsely),
// so that a detection loop allocates nothing per frame.
struct LedScratch {
  std::vector<std::uint8_t> visited;
  std::vector<int> touched;
  std::vector<int> stack;
};

// Finds LED blobs in one 8-bit mono image. The scan skips dark 16-pixel
// chunks, so a mostly dark frame costs little more than reading it.
LedDetection detect_leds(const cv::Mat& mono8, const LedDetectorConfig& cfg, LedScratch& scratch);
LedDetection detect_leds(const cv::Mat& mono8, const LedDetectorConfig& cfg = {});

struct LedMatchConfig {
  int expected_leds = 4;            // LEDs on the bar; 0 = any number (no bar identity)
  double max_dy_px = 6.0;           // epipolar band |y_l - y_r|
  double min_disparity_px = 40.0;   // x_l - x_r over the workspace (about 160-220 px here)
  double max_disparity_px = 400.0;
};

enum class LedMatchStatus : std::uint8_t {
  ok = 0,
  no_leds,          // nothing bright in one image
  count_mismatch,   // not the expected number of LEDs in one image (occluded, reflection)
  ambiguous,        // a blob has several partners in the band, or none
  order_mismatch,   // matched pairs do not keep the bar's top-to-bottom order
  overflow,         // too many bright components in one image
};
const char* to_string(LedMatchStatus s);

struct LedPair {
  Vec2 left_px;
  Vec2 right_px;
  // Index on the bar, 0 = lowest LED (the order of LedTool::led_heights_m);
  // -1 when expected_leds == 0.
  int bar_index = -1;
};

struct LedMatch {
  LedMatchStatus status = LedMatchStatus::no_leds;
  std::vector<LedPair> pairs;  // top to bottom in the image; empty unless ok
  bool ok() const { return status == LedMatchStatus::ok; }
};

LedMatch match_leds(const LedDetection& left, const LedDetection& right, const LedMatchConfig& cfg = {});

}  // namespace tdh::vision
