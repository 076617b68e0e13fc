#pragma once
// A measured figure that must stay at its expected value while the stereo
// model holds, tracked over a window: the pipe's 3-D diameter against the
// configured one (a camera panned in its mount changes the disparity, so the
// depth, so the measured diameter: thesis 4.2.2), or an epipolar residual.
// One frame is noisy and one detection can be wrong, so the verdict is the
// window's median, with hysteresis so it does not chatter at the threshold.
// Signed: a steady bias of either sign is the drift; noise around the
// expected value is not.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tdh::vision {

struct DriftMonitorConfig {
  std::size_t window = 30;       // samples in the median
  std::size_t min_samples = 15;  // no verdict before this many
  double degrade = 0.05;         // |median - expected| above this: drifted
  double recover = 0.03;         // ... below this again: healthy (<= degrade)
};

enum class DriftChange : std::uint8_t { none = 0, became_drifted, recovered };

struct DriftStatus {
  bool drifted = false;
  double median = 0.0;      // of the window, in the figure's own unit; NaN before any sample
  std::size_t samples = 0;  // in the window
};

class DriftMonitor {
 public:
  DriftMonitor(DriftMonitorConfig cfg, double expected);
  // Non-finite values are ignored.
  DriftChange add(double value);
  const DriftStatus& status() const { return status_; }
  double expected() const { return expected_; }
  void set_expected(double expected);  // a new expected value starts a new window
  void reset();                        // a new model: a new window, healthy

 private:
  DriftMonitorConfig cfg_;
  double expected_;
  std::vector<double> ring_;
  std::size_t head_ = 0;
  std::vector<double> scratch_;
  DriftStatus status_;
};

}  // namespace tdh::vision
