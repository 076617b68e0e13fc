#include "tdh/vision/encoder_history.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

namespace tdh::vision {
namespace {

EncoderSample sample(double t, double theta1, std::uint32_t counter) {
  return {t, Joints{theta1, 0.8 + theta1, -1.5 - theta1}, counter};
}

TEST(EncoderHistory, InterpolatesEachJointAtTheCaptureTime) {
  EncoderHistory h;
  ASSERT_EQ(h.push(sample(1.00, 0.10, 1)), EncoderPush::added);
  ASSERT_EQ(h.push(sample(1.01, 0.20, 2)), EncoderPush::added);
  const EncoderAt a = h.at(1.0075);
  ASSERT_EQ(a.status, EncoderLookup::interpolated);
  EXPECT_NEAR(a.joints.theta1_rad, 0.175, 1e-12);
  EXPECT_NEAR(a.joints.d2_m, 0.975, 1e-12);
  EXPECT_NEAR(a.joints.theta3_rad, -1.675, 1e-12);
  EXPECT_NEAR(a.age_s, -0.0025, 1e-12);
  EXPECT_NEAR(h.at(1.00).joints.theta1_rad, 0.10, 1e-12);
  EXPECT_NEAR(h.at(1.01).joints.theta1_rad, 0.20, 1e-12);
}

TEST(EncoderHistory, IgnoresRepeatedPollsAndOutOfOrderSamples) {
  EncoderHistory h;
  h.push(sample(1.0, 0.1, 7));
  EXPECT_EQ(h.push(sample(1.005, 0.1, 7)), EncoderPush::duplicate);
  EXPECT_EQ(h.push(sample(0.9, 0.1, 8)), EncoderPush::out_of_order);
  EXPECT_EQ(h.push(sample(1.0, 0.1, 8)), EncoderPush::out_of_order);
  EXPECT_EQ(h.size(), 1u);
}

TEST(EncoderHistory, ReportsCapturesOutsideTheHistory) {
  EncoderHistoryConfig cfg;
  cfg.capacity = 4;
  cfg.max_extrapolation_s = 0.02;
  EncoderHistory h(cfg);
  EXPECT_EQ(h.at(0.0).status, EncoderLookup::empty);
  for (std::uint32_t k = 0; k < 10; ++k) h.push(sample(k * 0.01, k * 0.01, k));
  EXPECT_EQ(h.size(), 4u);
  EXPECT_NEAR(h.oldest().time_s, 0.06, 1e-12);
  EXPECT_EQ(h.at(0.05).status, EncoderLookup::too_old);
  EXPECT_EQ(h.at(0.065).status, EncoderLookup::interpolated);
  const EncoderAt ex = h.at(0.10);
  EXPECT_EQ(ex.status, EncoderLookup::extrapolated);
  EXPECT_NEAR(ex.joints.theta1_rad, 0.10, 1e-12);  // the slope of the last two samples
  EXPECT_NEAR(ex.age_s, 0.01, 1e-12);
  EXPECT_TRUE(ex.ok());
  EXPECT_EQ(h.at(0.115).status, EncoderLookup::too_new);
  EXPECT_FALSE(h.at(0.115).ok());
}

TEST(EncoderHistory, RefusesToInterpolateAcrossAGap) {
  EncoderHistoryConfig cfg;
  cfg.max_gap_s = 0.1;
  EncoderHistory h(cfg);
  h.push(sample(0.0, 0.0, 1));
  h.push(sample(0.5, 0.5, 2));
  h.push(sample(0.51, 0.51, 3));
  EXPECT_EQ(h.at(0.25).status, EncoderLookup::gap);
  EXPECT_EQ(h.at(0.505).status, EncoderLookup::interpolated);
}

TEST(EncoderHistory, WrapsTheRingManyTimesWithoutLosingOrder) {
  EncoderHistoryConfig cfg;
  cfg.capacity = 16;
  EncoderHistory h(cfg);
  for (std::uint32_t k = 0; k < 1000; ++k) h.push(sample(k * 0.01, 0.001 * k, k));
  for (double t = 9.84; t < 9.99; t += 0.003) {
    const EncoderAt a = h.at(t);
    ASSERT_EQ(a.status, EncoderLookup::interpolated) << t;
    EXPECT_NEAR(a.joints.theta1_rad, 0.1 * t, 1e-9);
  }
}

TEST(EncoderHistory, ALineThroughTheSamplesAroundAFrameAveragesTheEncodersTimingJitter) {
  // The joint moves at 0.5 rad/s; each sample is stamped on the PLC's 10 ms
  // grid but was measured up to a few ms off it (the encoders' latency
  // jitter, 2 ms sigma): the two neighbours alone carry that error.
  EncoderHistory h;
  std::mt19937 gen(5);
  std::normal_distribution<double> jitter(0.0, 0.002);
  for (std::uint32_t k = 0; k < 200; ++k) {
    const double grid = 0.01 * k, measured = grid + jitter(gen);
    h.push(sample(grid, 0.5 * measured, k + 1));
  }
  double sum_near = 0.0, sum_fit = 0.0;
  int n = 0;
  for (double t = 0.2; t < 1.8; t += 0.0037) {
    const EncoderAt near = h.at(t), fit = h.fitted_at(t, 3);
    ASSERT_EQ(fit.status, EncoderLookup::interpolated);
    sum_near += std::abs(near.joints.theta1_rad - 0.5 * t);
    sum_fit += std::abs(fit.joints.theta1_rad - 0.5 * t);
    EXPECT_NEAR(fit.joints.d2_m - fit.joints.theta1_rad, 0.8, 1e-9);  // every joint by the same line
    ++n;
  }
  std::printf("mean error: neighbours %.3f mrad, 3 either side %.3f mrad\n", 1e3 * sum_near / n, 1e3 * sum_fit / n);
  EXPECT_LT(sum_fit, 0.6 * sum_near);
  // Three samples after the frame are needed: too_new until they are there.
  EXPECT_EQ(h.fitted_at(1.975, 3).status, EncoderLookup::too_new);
  EXPECT_EQ(h.fitted_at(1.955, 3).status, EncoderLookup::interpolated);
  EXPECT_EQ(h.fitted_at(-0.1, 3).status, EncoderLookup::too_old);
  EXPECT_EQ(h.fitted_at(1.975, 1).status, EncoderLookup::interpolated);  // 1: the neighbours, at()
}

TEST(EncoderHistory, TheFittedLookupRefusesSamplesAcrossAGap) {
  EncoderHistoryConfig cfg;
  cfg.max_gap_s = 0.1;
  EncoderHistory h(cfg);
  for (std::uint32_t k = 0; k < 10; ++k) h.push(sample(0.01 * k, 0.01 * k, k + 1));
  for (std::uint32_t k = 0; k < 10; ++k) h.push(sample(1.0 + 0.01 * k, 1.0 + 0.01 * k, k + 20));
  EXPECT_EQ(h.fitted_at(0.995, 3).status, EncoderLookup::gap);
  EXPECT_EQ(h.fitted_at(1.045, 3).status, EncoderLookup::interpolated);
  EXPECT_NEAR(h.fitted_at(1.045, 3).joints.theta1_rad, 1.045, 1e-9);
}

}  // namespace
}  // namespace tdh::vision
