#pragma once
// Online health of the stereo model: the epipolar residual of matched
// detections, tracked over time. For the thesis' near-parallel rig a matched
// point has y_l ~= y_r after the model's correction (the SDLT constraint,
// thesis 3.4); a camera knocked out of alignment (thesis 4.2.2) shows as a
// residual that grows and stays. One frame's residual is noisy and a bad
// detection can be large, so the decision uses the median of a window of
// frames, with hysteresis so the flag does not chatter at the threshold.
// An EWMA is kept beside it for the diagnostics (it reacts faster, but a few
// outliers move it).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tdh::vision {

struct EpipolarMonitorConfig {
  std::size_t window_frames = 150;   // about 5 s at 30 Hz
  std::size_t min_frames = 30;       // no verdict before this many residuals
  double degrade_px = 2.0;           // median above this: model degraded
  double recover_px = 1.2;           // median below this: healthy again (< degrade_px)
  double ewma_alpha = 0.05;
};

enum class EpipolarChange : std::uint8_t { none = 0, became_degraded, recovered };

struct EpipolarStatus {
  bool degraded = false;
  double median_px = 0.0;   // over the window
  double ewma_px = 0.0;
  std::size_t frames = 0;   // residuals in the window
  std::uint64_t total = 0;  // residuals seen
};

class EpipolarMonitor {
 public:
  explicit EpipolarMonitor(EpipolarMonitorConfig cfg = {});
  // One frame's residual (px, >= 0; typically the mean |y_l - y_r| of the
  // frame's matched points). Non-finite values are ignored.
  EpipolarChange add(double residual_px);
  const EpipolarStatus& status() const { return status_; }
  void reset();  // after a new model is installed

 private:
  EpipolarMonitorConfig cfg_;
  std::vector<double> ring_;
  std::size_t head_ = 0;
  mutable std::vector<double> scratch_;
  EpipolarStatus status_;
};

}  // namespace tdh::vision
