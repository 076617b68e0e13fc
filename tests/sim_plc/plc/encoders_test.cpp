#include "tdh/sim/plc/encoders.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace tdh::sim::plc {
namespace {

TEST(Encoders, QuantiseToTheConfiguredResolution) {
  EXPECT_DOUBLE_EQ(quantise(0.12345, 0.001), 0.123);
  EXPECT_DOUBLE_EQ(quantise(0.12351, 0.001), 0.124);
  EXPECT_DOUBLE_EQ(quantise(-0.00049, 0.001), 0.0);
  EXPECT_DOUBLE_EQ(quantise(0.7, 0.0), 0.7);
}

TEST(Encoders, ReportQuantisedValuesOfTheJointsLatencyAgo) {
  EncoderConfig c;
  c.theta_resolution_rad = 0.001;
  c.d2_resolution_m = 0.0001;
  c.latency_s = 0.020;
  Encoders e(c);
  // theta1 ramps at 1 rad/s, d2 at 0.1 m/s; scans every 10 ms.
  for (int k = 0; k <= 100; ++k) {
    const double t = 10.0 + 0.01 * k;
    e.record(t, {1.0 * (t - 10.0), 0.5 + 0.1 * (t - 10.0), -1.0});
  }
  const EncoderReading r = e.read(11.0);
  EXPECT_DOUBLE_EQ(r.sample_time_s, 11.0 - 0.020);
  EXPECT_NEAR(r.joints.theta1_rad, 0.980, 1e-12);  // the value 20 ms ago, on the 1 mrad grid
  EXPECT_NEAR(r.joints.d2_m, 0.5980, 1e-12);
  EXPECT_NEAR(r.joints.theta3_rad, -1.0, 1e-12);
  // Every report is a whole number of counts.
  EXPECT_NEAR(std::remainder(r.joints.theta1_rad, 0.001), 0.0, 1e-12);
  EXPECT_EQ(r.counter, 1u);
  EXPECT_EQ(e.read(11.0).counter, 2u);
}

TEST(Encoders, NoiseIsInCountsAndStaysOnTheGrid) {
  EncoderConfig c;
  c.theta_resolution_rad = 0.001;
  c.d2_resolution_m = 0.001;
  c.latency_s = 0.0;
  c.noise_counts = 1.0;
  Encoders e(c);
  e.record(0.0, {0.5, 0.5, 0.5});
  double sum2 = 0.0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const double v = e.read(0.0).joints.theta1_rad;
    EXPECT_NEAR(std::remainder(v, 0.001), 0.0, 1e-12);
    sum2 += (v - 0.5) * (v - 0.5);
  }
  // sigma 1 count plus the quantisation (1/12 count^2): about 1.04 counts rms.
  EXPECT_NEAR(std::sqrt(sum2 / n) / 0.001, 1.04, 0.08);
}

}  // namespace
}  // namespace tdh::sim::plc
