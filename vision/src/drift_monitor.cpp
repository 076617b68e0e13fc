#include "tdh/vision/drift_monitor.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tdh::vision {

DriftMonitor::DriftMonitor(DriftMonitorConfig cfg, double expected) : cfg_(cfg), expected_(expected) {
  if (cfg_.window == 0 || cfg_.min_samples == 0 || cfg_.min_samples > cfg_.window)
    throw std::invalid_argument("DriftMonitor: 0 < min_samples <= window");
  if (!(cfg_.recover <= cfg_.degrade) || !(cfg_.recover >= 0.0))
    throw std::invalid_argument("DriftMonitor: 0 <= recover <= degrade");
  reset();
}

void DriftMonitor::reset() {
  ring_.clear();
  head_ = 0;
  status_ = DriftStatus{};
  status_.median = NAN;
}

void DriftMonitor::set_expected(double expected) {
  if (expected == expected_) return;
  expected_ = expected;
  reset();
}

DriftChange DriftMonitor::add(double value) {
  if (!std::isfinite(value)) return DriftChange::none;
  if (ring_.size() < cfg_.window) {
    ring_.push_back(value);
  } else {
    ring_[head_] = value;
    head_ = (head_ + 1) % cfg_.window;
  }
  // The median proper: the mean of the two middle values of an even window,
  // so noise alternating about the expected value is not taken as a bias.
  scratch_.assign(ring_.begin(), ring_.end());
  const auto mid = scratch_.begin() + static_cast<std::ptrdiff_t>(scratch_.size() / 2);
  std::nth_element(scratch_.begin(), mid, scratch_.end());
  status_.median = *mid;
  if (scratch_.size() % 2 == 0) status_.median = 0.5 * (status_.median + *std::max_element(scratch_.begin(), mid));
  status_.samples = ring_.size();
  if (ring_.size() < cfg_.min_samples) return DriftChange::none;
  const double off = std::abs(status_.median - expected_);
  if (!status_.drifted && off > cfg_.degrade) {
    status_.drifted = true;
    return DriftChange::became_drifted;
  }
  if (status_.drifted && off < cfg_.recover) {
    status_.drifted = false;
    return DriftChange::recovered;
  }
  return DriftChange::none;
}

}  // namespace tdh::vision
