#include "tdh/drivers/camera/auto_exposure.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::drivers::camera {

namespace {

// Whether a camera took `asked`: cameras round exposure times to their own
// steps (whole microseconds, line times) and gains to theirs.
bool took(const ExposureSetting& seen, const ExposureSetting& asked) {
  return std::abs(seen.exposure_us - asked.exposure_us) <= 0.01 * asked.exposure_us + 1.0 &&
         std::abs(seen.gain_db - asked.gain_db) <= 0.51;
}

// A faint pipe is brought 10 % above the contrast floor, and a step darker
// keeps it there: between the two, no change (no hunting on the pipe's
// frame-to-frame noise).
constexpr double kPipeHeadroom = 1.1;

}  // namespace

AutoExposure::AutoExposure(AutoExposureConfig cfg, ExposureSetting start) : cfg_(cfg), cur_(start) {}

std::optional<ExposureSetting> AutoExposure::update(const ExposureMeasure& m) {
  if (!cfg_.enabled) {
    holding_ = "disabled";
    return std::nullopt;
  }
  const double t = m.capture_time_s;
  if (!took(m.left, cur_) || !took(m.right, cur_)) {
    // An image from before the last change, or a camera that took something
    // else: after settle_timeout_s, what the left camera shows is the start.
    if (mismatch_since_s_ < 0.0) mismatch_since_s_ = t;
    if (t - mismatch_since_s_ < cfg_.settle_timeout_s || !took(m.left, m.right)) {
      holding_ = "settling";
      return std::nullopt;
    }
    cur_ = m.left;
  }
  mismatch_since_s_ = -1.0;
  const double level = 0.5 * (m.level_dn[0] + m.level_dn[1]);
  const double saturated = std::max(m.saturated[0], m.saturated[1]);
  last_level_ = level;
  if (t - asked_s_ < cfg_.interval_s) {
    holding_ = "rate";
    return std::nullopt;
  }
  const double contrast = m.pipe_contrast_dn;
  const bool pipe_faint = cfg_.min_pipe_contrast_dn > 0.0 && contrast >= 0.0 && contrast < cfg_.min_pipe_contrast_dn;
  double ratio = 1.0;
  if (saturated > cfg_.max_saturated) {
    // Clipped highlights say nothing about how far over it is: one full step.
    ratio = 1.0 / cfg_.max_step;
  } else if (pipe_faint && level < cfg_.max_level_dn && saturated <= 0.5 * cfg_.max_saturated) {
    // The pipe barely stands out: brighter by what brings its contrast to
    // the floor, as far as the deck's ceiling allows.
    ratio = std::min({kPipeHeadroom * cfg_.min_pipe_contrast_dn / std::max(contrast, 1.0), cfg_.max_step,
                      cfg_.max_level_dn / std::max(level, 1.0)});
  } else if (std::abs(level - cfg_.target_level_dn) <= cfg_.tolerance_dn) {
    holding_ = "on target";
    return std::nullopt;
  } else if (level < cfg_.target_level_dn && saturated > 0.5 * cfg_.max_saturated) {
    // Dark on the whole but with highlights near clipping (a floodlight in
    // view): brighter would clip them.
    holding_ = "clipped";
    return std::nullopt;
  } else {
    ratio = std::clamp(cfg_.target_level_dn / std::max(level, 1.0), 1.0 / cfg_.max_step, cfg_.max_step);
    if (ratio < 1.0 && cfg_.min_pipe_contrast_dn > 0.0 && contrast >= 0.0) {
      // Darker, but not so far that the pipe fades under the floor.
      ratio = std::max(ratio, kPipeHeadroom * cfg_.min_pipe_contrast_dn / std::max(contrast, 1.0));
      if (ratio >= 0.99) {
        holding_ = "pipe contrast";
        return std::nullopt;
      }
    }
  }
  const double brightness = cur_.exposure_us * std::pow(10.0, cur_.gain_db / 20.0) * ratio;
  ExposureSetting next;
  next.exposure_us = std::clamp(brightness, cfg_.min_exposure_us, cfg_.max_exposure_us);
  const double rest = brightness / next.exposure_us;
  next.gain_db = std::clamp(20.0 * std::log10(rest), 0.0, cfg_.max_gain_db);
  // Whole microseconds and tenths of a dB: what cameras take.
  next.exposure_us = std::round(next.exposure_us);
  next.gain_db = std::round(next.gain_db * 10.0) / 10.0;
  if (took(next, cur_) && took(cur_, next)) {
    holding_ = "at limit";
    return std::nullopt;
  }
  holding_.clear();
  cur_ = next;
  asked_s_ = t;
  return next;
}

}  // namespace tdh::drivers::camera
