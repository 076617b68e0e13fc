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

EncoderAt EncoderHistory::fitted_at(double time_s, std::size_t each_side) const {
  if (each_side <= 1) return at(time_s);
  EncoderAt r;
  if (size_ == 0) return r;
  r.age_s = time_s - newest().time_s;
  if (time_s < oldest().time_s) {
    r.status = EncoderLookup::too_old;
    return r;
  }
  // The first sample newer than time_s.
  std::size_t hi = size_;
  {
    std::size_t lo = 0, h = size_;
    while (lo < h) {
      const std::size_t mid = (lo + h) / 2;
      if (nth(mid).time_s <= time_s)
        lo = mid + 1;
      else
        h = mid;
    }
    hi = lo;
  }
  if (hi + each_side > size_) {
    r.status = EncoderLookup::too_new;  // wait for the samples after it
    return r;
  }
  if (hi < each_side) {
    r.status = EncoderLookup::too_old;
    return r;
  }
  const std::size_t first = hi - each_side, end = hi + each_side;
  for (std::size_t i = first + 1; i < end; ++i) {
    if (nth(i).time_s - nth(i - 1).time_s > cfg_.max_gap_s) {
      r.status = EncoderLookup::gap;
      return r;
    }
  }
  // Least squares q = q0 + v (t - time_s) per joint; q0 is the answer.
  double st = 0, stt = 0, n = 0;
  double sq[3] = {0, 0, 0}, stq[3] = {0, 0, 0};
  for (std::size_t i = first; i < end; ++i) {
    const EncoderSample& s = nth(i);
    const double dt = s.time_s - time_s;
    const double q[3] = {s.joints.theta1_rad, s.joints.d2_m, s.joints.theta3_rad};
    st += dt;
    stt += dt * dt;
    n += 1.0;
    for (int k = 0; k < 3; ++k) {
      sq[k] += q[k];
      stq[k] += dt * q[k];
    }
  }
  const double den = n * stt - st * st;
  if (!(den > 0.0)) return at(time_s);
  double q0[3];
  for (int k = 0; k < 3; ++k) q0[k] = (stt * sq[k] - st * stq[k]) / den;
  r.joints = {q0[0], q0[1], q0[2]};
  r.status = EncoderLookup::interpolated;
  return r;
}

}  // namespace tdh::vision
