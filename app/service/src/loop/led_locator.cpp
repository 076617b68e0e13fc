// The LED locator of the in-situ calibration on vision's LED detector.
#include "tdh/service/frame_source.hpp"
#include "tdh/vision/detect_leds.hpp"

namespace tdh::service {

namespace {

class DetectLedLocator : public LedLocator {
 public:
  DetectLedLocator(const vision::LedDetectorConfig& detect, const vision::LedMatchConfig& match)
      : detect_(detect), match_(match) {}
  LedObservation locate(const cv::Mat& left, const cv::Mat& right, int expected_leds) override {
    LedObservation out;
    const vision::LedDetection l = vision::detect_leds(left, detect_, scratch_l_);
    const vision::LedDetection r = vision::detect_leds(right, detect_, scratch_r_);
    match_.expected_leds = expected_leds;
    const vision::LedMatch m = vision::match_leds(l, r, match_);
    if (!m.ok()) {
      out.why = vision::to_string(m.status);
      return out;
    }
    for (const auto& p : m.pairs) {
      out.left_px.push_back(p.left_px);
      out.right_px.push_back(p.right_px);
    }
    out.ok = true;
    return out;
  }

 private:
  vision::LedDetectorConfig detect_;
  vision::LedMatchConfig match_;
  vision::LedScratch scratch_l_, scratch_r_;
};

}  // namespace

std::unique_ptr<LedLocator> make_led_locator(const vision::LedDetectorConfig& detect,
                                             const vision::LedMatchConfig& match) {
  return std::make_unique<DetectLedLocator>(detect, match);
}

}  // namespace tdh::service
