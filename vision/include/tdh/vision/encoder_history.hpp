#pragma once
// Timestamped encoder samples from the PLC, kept in a fixed ring, so that a
// frame is paired with the joints at its capture time rather than with the
// latest sample: the cameras turn with the torso (thesis 4.1, 5.4), and at
// 0.6 rad/s a 30 ms mismatch in theta1 is 18 mrad, about 3 cm at 1.8 m.
//
// Samples are stamped by the caller on arrival (seconds on a monotonic clock)
// and must come in time order. A new sample is recognised by the PLC's sample
// counter; a repeated counter is a repeated poll, not a new measurement.
#include "tdh/vision/kinematics.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tdh::vision {

struct EncoderSample {
  double time_s = 0.0;
  Joints joints;
  std::uint32_t counter = 0;  // the PLC's sample counter
};

enum class EncoderPush : std::uint8_t {
  added = 0,
  duplicate,     // same counter as the newest sample: ignored
  out_of_order,  // older than the newest sample, or not finite: ignored
};

enum class EncoderLookup : std::uint8_t {
  interpolated = 0,  // between two samples no farther apart than max_gap_s
  extrapolated,      // after the newest sample, within max_extrapolation_s
  empty,             // no samples yet
  too_old,           // before the oldest sample kept
  too_new,           // after the newest sample by more than max_extrapolation_s
  gap,               // the two samples around the time are farther apart than max_gap_s
};
const char* to_string(EncoderLookup s);

struct EncoderAt {
  EncoderLookup status = EncoderLookup::empty;
  Joints joints;               // meaningful for interpolated and extrapolated
  double age_s = 0.0;          // time minus the newest sample's time (negative: in the past)
  bool ok() const { return status == EncoderLookup::interpolated || status == EncoderLookup::extrapolated; }
};

struct EncoderHistoryConfig {
  std::size_t capacity = 256;          // about 2.5 s of 10 ms PLC samples
  double max_extrapolation_s = 0.05;   // capture newer than the newest sample by at most this
  double max_gap_s = 0.2;              // two samples this far apart do not interpolate
};

class EncoderHistory {
 public:
  explicit EncoderHistory(EncoderHistoryConfig cfg = {});

  EncoderPush push(const EncoderSample& s);
  // Joints at time_s, linear in each joint between the samples around it
  // (the encoders are sampled much faster than the joints change speed).
  // Extrapolation uses the slope of the two newest samples.
  EncoderAt at(double time_s) const;
  // Joints at time_s from a straight line fitted, joint by joint, to the
  // `each_side` samples before and after it (least squares): the encoders'
  // own timing jitter and noise averaged out, for the in-situ calibration,
  // which can wait for the samples after a frame. too_new until that many
  // samples after time_s have arrived; gap when the samples used span more
  // than max_gap_s between neighbours; each_side 1 is at().
  EncoderAt fitted_at(double time_s, std::size_t each_side) const;

  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  const EncoderSample& newest() const;  // precondition: !empty()
  const EncoderSample& oldest() const;  // precondition: !empty()
  void clear() { size_ = 0; head_ = 0; }

 private:
  const EncoderSample& nth(std::size_t i) const;  // 0 = oldest
  EncoderHistoryConfig cfg_;
  std::vector<EncoderSample> ring_;
  std::size_t head_ = 0;  // index of the next write
  std::size_t size_ = 0;
};

}  // namespace tdh::vision
