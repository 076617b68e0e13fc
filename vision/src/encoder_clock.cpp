#include "tdh/vision/encoder_clock.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tdh::vision {

EncoderClock::EncoderClock(EncoderClockConfig cfg) : cfg_(cfg) {
  cfg_.window = std::max<std::size_t>(cfg_.window, 4);
  cfg_.min_samples = std::clamp<std::size_t>(cfg_.min_samples, 4, cfg_.window);
  cfg_.counter_bits = std::clamp(cfg_.counter_bits, 2u, 32u);
  cfg_.regrid_samples = std::clamp<std::size_t>(cfg_.regrid_samples, 2, cfg_.window);
}

bool EncoderClock::stamp_plc(double arrival_s, double plc_time_s, double& t) {
  if (!std::isfinite(plc_time_s)) return false;
  if (std::isfinite(plc_last_raw_s_)) {
    double d = plc_time_s - plc_last_raw_s_;
    if (cfg_.plc_time_wrap_s > 0.0 && d < -0.5 * cfg_.plc_time_wrap_s) d += cfg_.plc_time_wrap_s;
    const double gap = plc_window_.empty() ? 0.0 : arrival_s - (plc_window_.back().first + plc_window_.back().second);
    // A clock that stands still is not written (or not a clock); one that
    // jumps back, or a long silence, starts the offset afresh.
    if (d == 0.0) return false;
    if (d < 0.0 || d > cfg_.max_gap_s || gap > cfg_.max_gap_s) {
      plc_window_.clear();
    } else {
      plc_unwrapped_s_ += d;
    }
  }
  if (plc_window_.empty()) plc_unwrapped_s_ = plc_time_s;
  plc_last_raw_s_ = plc_time_s;
  plc_window_.emplace_back(plc_unwrapped_s_, arrival_s - plc_unwrapped_s_);
  if (plc_window_.size() > cfg_.window) plc_window_.pop_front();
  double offset = std::numeric_limits<double>::infinity();
  for (const auto& p : plc_window_) offset = std::min(offset, p.second);
  t = plc_unwrapped_s_ + offset;
  return true;
}

double EncoderClock::stamp(double arrival_s, std::uint32_t counter, double plc_time_s) {
  const std::uint64_t modulus = std::uint64_t{1} << cfg_.counter_bits;
  counter = static_cast<std::uint32_t>(counter % modulus);
  if (!window_.empty()) {
    if (counter == last_counter_) return last_stamp_s_;
    const std::uint64_t delta = (counter + modulus - last_counter_) % modulus;
    const double gap = arrival_s - window_.back().arrival_s;
    // A counter that went backwards (more than half the range ahead) or a long
    // silence: the PLC restarted or the link was lost; the old line is void.
    if (delta > modulus / 2 || !std::isfinite(gap) || gap > cfg_.max_gap_s) {
      window_.clear();
      period_s_ = 0.0;
      late_run_ = 0;
      after_regrid_ = false;
    } else {
      n_ += static_cast<double>(delta);
    }
  }
  if (window_.empty()) n_ = 0.0;
  last_counter_ = counter;
  window_.push_back({n_, arrival_s});
  if (window_.size() > cfg_.window) window_.pop_front();
  refit();
  double t = arrival_s;
  if (period_s_ > 0.0) {
    const double line = offset_s_ + period_s_ * n_;
    // Later than the line by more than half a scan, sample after sample, by
    // the same amount and spaced like scans: the PLC skipped scans and its
    // grid moved; lay the line through these. A queue of delayed writes
    // draining (a TCP retransmit) is late too, but by less and less, its
    // samples bunched together: that is jitter, the line stays.
    const double lateness = arrival_s - line;
    const double spacing = window_.size() >= 2 ? arrival_s - window_[window_.size() - 2].arrival_s : 0.0;
    if (lateness > 0.5 * period_s_ && spacing > 0.5 * period_s_ * static_cast<double>(n_ - window_[window_.size() - 2].n)) {
      if (late_run_ == 0) late_min_ = late_max_ = lateness;
      late_min_ = std::min(late_min_, lateness);
      late_max_ = std::max(late_max_, lateness);
      late_run_ = late_max_ - late_min_ < 0.5 * period_s_ ? late_run_ + 1 : 0;
    } else {
      late_run_ = 0;
    }
    if (late_run_ >= cfg_.regrid_samples) {
      window_.erase(window_.begin(), window_.end() - static_cast<std::ptrdiff_t>(late_run_));
      late_run_ = 0;
      after_regrid_ = true;
      refit();
    }
    if (period_s_ > 0.0) t = std::min(arrival_s, offset_s_ + period_s_ * n_);
  }
  double tp = 0.0;
  used_plc_time_ = stamp_plc(arrival_s, plc_time_s, tp);
  if (used_plc_time_) t = tp;
  last_stamp_s_ = t - cfg_.latency_s;
  return last_stamp_s_;
}

void EncoderClock::refit() {
  const double previous = period_s_;
  period_s_ = 0.0;
  if (window_.size() < cfg_.min_samples) {
    // Just after a regrid: the period is the PLC's still; only the offset moved.
    if (previous > 0.0 && window_.size() >= 2) {
      double offset = std::numeric_limits<double>::infinity();
      for (const Point& p : window_) offset = std::min(offset, p.arrival_s - previous * p.n);
      period_s_ = previous;
      offset_s_ = offset;
    }
    return;
  }
  const Point& first = window_.front();
  const Point& last = window_.back();
  if (!(last.n > first.n)) return;
  // Slope through the ends, then through the lowest point of each half under
  // it: both lie on the lower envelope, far apart, so jitter hardly tilts it.
  const double t0 = (last.arrival_s - first.arrival_s) / (last.n - first.n);
  const std::size_t half = window_.size() / 2;
  auto lowest = [&](std::size_t from, std::size_t to) {
    std::size_t best = from;
    for (std::size_t i = from; i < to; ++i) {
      if (window_[i].arrival_s - t0 * window_[i].n < window_[best].arrival_s - t0 * window_[best].n) best = i;
    }
    return window_[best];
  };
  const Point a = lowest(0, half), b = lowest(half, window_.size());
  const double slope = b.n > a.n ? (b.arrival_s - a.arrival_s) / (b.n - a.n) : t0;
  if (!(slope > 0.0) || !std::isfinite(slope)) return;
  // A PLC's scan period does not change: a fit of a short window (after a
  // regrid) far from the previous one, bunched arrivals, keeps the period.
  if (window_.size() >= cfg_.window / 2) after_regrid_ = false;
  const double period = after_regrid_ && previous > 0.0 && std::abs(slope / previous - 1.0) > 0.05 ? previous : slope;
  double offset = std::numeric_limits<double>::infinity();
  for (const Point& p : window_) offset = std::min(offset, p.arrival_s - period * p.n);
  period_s_ = period;
  offset_s_ = offset;
}

}  // namespace tdh::vision
