#include "tdh/vision/encoder_history.hpp"

#include <cmath>

namespace tdh::vision {

const char* to_string(EncoderLookup s) {
  switch (s) {
    case EncoderLookup::interpolated: return "interpolated";
    case EncoderLookup::extrapolated: return "extrapolated";
    case EncoderLookup::empty: return "no encoder samples";
    case EncoderLookup::too_old: return "capture older than the encoder history";
    case EncoderLookup::too_new: return "capture beyond the extrapolation limit";
    case EncoderLookup::gap: return "gap in the encoder samples";
  }
  return "unknown";
}

EncoderHistory::EncoderHistory(EncoderHistoryConfig cfg) : cfg_(cfg) {
  if (cfg_.capacity < 2) cfg_.capacity = 2;
  ring_.resize(cfg_.capacity);
}

const EncoderSample& EncoderHistory::nth(std::size_t i) const {
  return ring_[(head_ + ring_.size() - size_ + i) % ring_.size()];
}
const EncoderSample& EncoderHistory::newest() const { return nth(size_ - 1); }
const EncoderSample& EncoderHistory::oldest() const { return nth(0); }

EncoderPush EncoderHistory::push(const EncoderSample& s) {
  if (!std::isfinite(s.time_s) || !std::isfinite(s.joints.theta1_rad) || !std::isfinite(s.joints.d2_m) ||
      !std::isfinite(s.joints.theta3_rad))
    return EncoderPush::out_of_order;
  if (size_ > 0) {
    const EncoderSample& last = newest();
    if (s.counter == last.counter) return EncoderPush::duplicate;
    if (s.time_s <= last.time_s) return EncoderPush::out_of_order;
  }
  ring_[head_] = s;
  head_ = (head_ + 1) % ring_.size();
  if (size_ < ring_.size()) ++size_;
  return EncoderPush::added;
}

namespace {
Joints lerp(const Joints& a, const Joints& b, double u) {
  return {a.theta1_rad + u * (b.theta1_rad - a.theta1_rad), a.d2_m + u * (b.d2_m - a.d2_m),
          a.theta3_rad + u * (b.theta3_rad - a.theta3_rad)};
}
}  // namespace

EncoderAt EncoderHistory::at(double time_s) const {
  EncoderAt r;
  if (size_ == 0) return r;
  const EncoderSample& last = newest();
  r.age_s = time_s - last.time_s;
  if (time_s < oldest().time_s) {
    r.status = EncoderLookup::too_old;
    return r;
  }
  if (time_s >= last.time_s) {
    if (time_s - last.time_s > cfg_.max_extrapolation_s) {
      r.status = EncoderLookup::too_new;
      return r;
    }
    if (size_ == 1 || time_s == last.time_s) {
      r.status = time_s == last.time_s ? EncoderLookup::interpolated : EncoderLookup::extrapolated;
      r.joints = last.joints;
      return r;
    }
    const EncoderSample& prev = nth(size_ - 2);
    if (last.time_s - prev.time_s > cfg_.max_gap_s) {
      // The slope would span a gap; hold the newest value, it is close enough in time.
      r.joints = last.joints;
    } else {
      r.joints = lerp(prev.joints, last.joints, (time_s - prev.time_s) / (last.time_s - prev.time_s));
    }
    r.status = EncoderLookup::extrapolated;
    return r;
  }
  // Binary search for the first sample newer than time_s.
  std::size_t lo = 0, hi = size_ - 1;  // nth(lo) <= time_s < nth(hi)
  while (hi - lo > 1) {
    const std::size_t mid = (lo + hi) / 2;
    if (nth(mid).time_s <= time_s)
      lo = mid;
    else
      hi = mid;
  }
  const EncoderSample& a = nth(lo);
  const EncoderSample& b = nth(hi);
  if (b.time_s - a.time_s > cfg_.max_gap_s) {
    r.status = EncoderLookup::gap;
    return r;
  }
  r.joints = lerp(a.joints, b.joints, (time_s - a.time_s) / (b.time_s - a.time_s));
  r.status = EncoderLookup::interpolated;
  return r;
}

}  // namespace tdh::vision
