#pragma once
// The absolute joint encoders read by the PLC (thesis Appendix A). They
// measure the joint values (the nominal kinematics the vision box uses),
// while the world moves the true tool with the arm sag of thesis 6.1.5:
// that difference is the systematic error the in-situ calibration absorbs.
//
// A reading at time t is the joint value at t - latency - jitter, plus noise
// in counts, quantised to the resolution (round to the nearest count).
#include "tdh/sim/scenario_plc.hpp"
#include "tdh/sim/world.hpp"

#include <cstdint>
#include <deque>
#include <random>

namespace tdh::sim::plc {

struct EncoderConfig {
  double theta_resolution_rad = 9.587e-05;
  double d2_resolution_m = 0.0001;
  double latency_s = 0.004;
  double jitter_s = 0.0;     // 1 sigma added to the latency per reading (never below 0)
  double noise_counts = 0.0; // 1 sigma
  unsigned seed = 1;
};
EncoderConfig encoder_config(const World& world, const EncoderSpec& spec, unsigned seed);

struct EncoderReading {
  Joints joints;             // quantised, delayed, noisy
  std::uint32_t counter = 0; // increments with every reading
  double sample_time_s = 0.0;  // when the joints had this value (t - latency)
  double read_time_s = 0.0;    // the scan that latched them (t): the PLC's clock of the sample
};

// Quantisation to the nearest multiple of resolution (resolution 0: none).
double quantise(double value, double resolution);

class Encoders {
 public:
  explicit Encoders(EncoderConfig cfg);
  // The joints really are at q at t_s (called once per scan, t increasing).
  void record(double t_s, const Joints& q);
  // What the encoders report at t_s.
  EncoderReading read(double t_s);
  const EncoderConfig& config() const { return cfg_; }

 private:
  Joints at(double t_s) const;
  EncoderConfig cfg_;
  std::deque<std::pair<double, Joints>> hist_;
  std::mt19937 rng_;
  std::uint32_t counter_ = 0;
};

}  // namespace tdh::sim::plc
