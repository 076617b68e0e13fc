#include "tdh/vision/epipolar_monitor.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::vision {

EpipolarMonitor::EpipolarMonitor(EpipolarMonitorConfig cfg) : cfg_(cfg) {
  if (cfg_.window_frames == 0) cfg_.window_frames = 1;
  cfg_.min_frames = std::clamp<std::size_t>(cfg_.min_frames, 1, cfg_.window_frames);
  if (cfg_.recover_px > cfg_.degrade_px) cfg_.recover_px = cfg_.degrade_px;
  ring_.assign(cfg_.window_frames, 0.0);
  scratch_.reserve(cfg_.window_frames);
}

void EpipolarMonitor::reset() {
  head_ = 0;
  status_ = {};
}

EpipolarChange EpipolarMonitor::add(double residual_px) {
  if (!std::isfinite(residual_px)) return EpipolarChange::none;
  residual_px = std::abs(residual_px);
  ring_[head_] = residual_px;
  head_ = (head_ + 1) % ring_.size();
  if (status_.frames < ring_.size()) ++status_.frames;
  status_.ewma_px = status_.total == 0 ? residual_px
                                       : status_.ewma_px + cfg_.ewma_alpha * (residual_px - status_.ewma_px);
  ++status_.total;

  scratch_.assign(ring_.begin(), ring_.begin() + static_cast<std::ptrdiff_t>(status_.frames));
  auto mid = scratch_.begin() + static_cast<std::ptrdiff_t>(scratch_.size() / 2);
  std::nth_element(scratch_.begin(), mid, scratch_.end());
  status_.median_px = *mid;
  if (scratch_.size() % 2 == 0) {
    const double below = *std::max_element(scratch_.begin(), mid);
    status_.median_px = 0.5 * (status_.median_px + below);
  }

  if (status_.frames < cfg_.min_frames) return EpipolarChange::none;
  if (!status_.degraded && status_.median_px > cfg_.degrade_px) {
    status_.degraded = true;
    return EpipolarChange::became_degraded;
  }
  if (status_.degraded && status_.median_px < cfg_.recover_px) {
    status_.degraded = false;
    return EpipolarChange::recovered;
  }
  return EpipolarChange::none;
}

}  // namespace tdh::vision
