#include "tdh/sim/plc/encoders.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::sim::plc {

EncoderConfig encoder_config(const World& world, const EncoderSpec& spec, unsigned seed) {
  EncoderConfig c;
  c.theta_resolution_rad = world.noise.encoder_theta_resolution_rad;
  c.d2_resolution_m = world.noise.encoder_d2_resolution_m;
  c.latency_s = spec.latency_s;
  c.jitter_s = world.noise.timing_jitter_s;
  c.noise_counts = spec.noise_counts;
  c.seed = seed;
  return c;
}

double quantise(double value, double resolution) {
  if (!(resolution > 0.0)) return value;
  return std::round(value / resolution) * resolution;
}

Encoders::Encoders(EncoderConfig cfg) : cfg_(cfg), rng_(cfg.seed) {}

void Encoders::record(double t_s, const Joints& q) {
  if (!hist_.empty() && t_s < hist_.back().first) return;
  hist_.emplace_back(t_s, q);
  // Keep one second (or at least a few samples) beyond the longest latency asked for.
  const double keep_s = cfg_.latency_s + 6.0 * cfg_.jitter_s + 1.0;
  while (hist_.size() > 4 && hist_.front().first < t_s - keep_s) hist_.pop_front();
}

Joints Encoders::at(double t_s) const {
  if (hist_.empty()) return {};
  if (t_s <= hist_.front().first) return hist_.front().second;
  if (t_s >= hist_.back().first) return hist_.back().second;
  auto hi = std::upper_bound(hist_.begin(), hist_.end(), t_s,
                             [](double t, const std::pair<double, Joints>& s) { return t < s.first; });
  const auto& [t1, q1] = *hi;
  const auto& [t0, q0] = *(hi - 1);
  const double u = (t_s - t0) / (t1 - t0);
  return {q0.theta1_rad + u * (q1.theta1_rad - q0.theta1_rad), q0.d2_m + u * (q1.d2_m - q0.d2_m),
          q0.theta3_rad + u * (q1.theta3_rad - q0.theta3_rad)};
}

EncoderReading Encoders::read(double t_s) {
  double latency = cfg_.latency_s;
  if (cfg_.jitter_s > 0.0) {
    std::normal_distribution<double> j(0.0, cfg_.jitter_s);
    latency = std::max(0.0, latency + j(rng_));
  }
  EncoderReading r;
  r.sample_time_s = t_s - latency;
  r.read_time_s = t_s;
  Joints q = at(r.sample_time_s);
  if (cfg_.noise_counts > 0.0) {
    std::normal_distribution<double> n(0.0, cfg_.noise_counts);
    q.theta1_rad += n(rng_) * cfg_.theta_resolution_rad;
    q.d2_m += n(rng_) * cfg_.d2_resolution_m;
    q.theta3_rad += n(rng_) * cfg_.theta_resolution_rad;
  }
  r.joints = {quantise(q.theta1_rad, cfg_.theta_resolution_rad), quantise(q.d2_m, cfg_.d2_resolution_m),
              quantise(q.theta3_rad, cfg_.theta_resolution_rad)};
  r.counter = ++counter_;
  return r;
}

}  // namespace tdh::sim::plc
