#include "tdh/vision/kalman.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace tdh::vision {
namespace {

constexpr double kFrame_s = 1.0 / 30.0;

TEST(GrabPointFilter, PredictionCancelsLatencyOnAMovingPipe) {
  // A grab point moving at 0.2 m/s, measured with 5 mm noise at 30 Hz; the
  // set-point is used 60 ms after the capture. The raw (latest) measurement
  // is then 12 mm behind; the prediction must be well within that.
  // A steady pipe: the filter tuned for it (sigma_a 0.5 m/s^2; the service's
  // default of 2 m/s^2 is tuned for a fast sway and trusts the data more).
  GrabFilterConfig cfg;
  cfg.meas_sigma_m = 0.005;
  cfg.accel_sigma_mps2 = 0.5;
  GrabPointFilter f(cfg);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.005);
  const Vec2 p0(0.1, 1.7), v(0.2, -0.05);
  double sum_sq = 0.0;
  int n = 0;
  for (int k = 0; k < 300; ++k) {
    const double t = k * kFrame_s;
    const Vec2 truth = p0 + v * t;
    f.update(t, truth + Vec2(noise(rng), noise(rng)));
    if (k >= 60) {
      auto e = f.predict(t + 0.060);
      ASSERT_TRUE(e.has_value());
      sum_sq += (e->position_m - (p0 + v * (t + 0.060))).squaredNorm();
      ++n;
    }
  }
  const double rms = std::sqrt(sum_sq / n);
  EXPECT_LT(rms, 0.006);  // raw measurement + lag: sqrt(5^2*2 + 12^2) ~ 14 mm
  auto e = f.predict(300 * kFrame_s);
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->velocity_mps.x(), 0.2, 0.05);  // sigma_a = 0.5 m/s^2 keeps it agile, hence noisy
  EXPECT_NEAR(e->velocity_mps.y(), -0.05, 0.05);
}

TEST(GrabPointFilter, SmoothsAStationaryPointBelowTheRawNoise) {
  GrabFilterConfig cfg;
  cfg.meas_sigma_m = 0.01;
  cfg.accel_sigma_mps2 = 0.2;
  GrabPointFilter f(cfg);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  const Vec2 truth(-0.2, 1.8);
  double raw_sq = 0.0, filt_sq = 0.0;
  int n = 0;
  for (int k = 0; k < 600; ++k) {
    const double t = k * kFrame_s;
    const Vec2 z = truth + Vec2(noise(rng), noise(rng));
    f.update(t, z);
    if (k >= 60) {
      raw_sq += (z - truth).squaredNorm();
      filt_sq += (f.predict(t)->position_m - truth).squaredNorm();
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(filt_sq / n), 0.5 * std::sqrt(raw_sq / n));
}

TEST(GrabPointFilter, GatesASingleOutlierAndKeepsTheRawInDiagnostics) {
  GrabPointFilter f;
  for (int k = 0; k < 30; ++k) f.update(k * kFrame_s, Vec2(0.0, 1.6));
  const Vec2 before = f.predict(29 * kFrame_s)->position_m;
  EXPECT_EQ(f.update(30 * kFrame_s, Vec2(0.3, 1.6)), FilterUpdate::rejected_outlier);
  EXPECT_GT(f.diagnostics().last_mahalanobis2, f.config().gate_chi2);
  EXPECT_DOUBLE_EQ(f.diagnostics().last_raw_m.x(), 0.3);
  EXPECT_NEAR((f.predict(30 * kFrame_s)->position_m - before).norm(), 0.0, 1e-3);
  EXPECT_EQ(f.update(31 * kFrame_s, Vec2(0.0, 1.6)), FilterUpdate::accepted);
  EXPECT_EQ(f.diagnostics().rejected, 1u);
}

TEST(GrabPointFilter, ReinitialisesAfterARunOfOutliers) {
  GrabFilterConfig cfg;
  cfg.max_consecutive_outliers = 4;
  GrabPointFilter f(cfg);
  for (int k = 0; k < 30; ++k) f.update(k * kFrame_s, Vec2(0.0, 1.6));
  for (int k = 0; k < 3; ++k)
    EXPECT_EQ(f.update((30 + k) * kFrame_s, Vec2(0.4, 1.9)), FilterUpdate::rejected_outlier);
  EXPECT_EQ(f.update(33 * kFrame_s, Vec2(0.4, 1.9)), FilterUpdate::reinitialised);
  EXPECT_NEAR(f.predict(33 * kFrame_s)->position_m.x(), 0.4, 1e-12);
  EXPECT_EQ(f.diagnostics().reinitialisations, 1u);
}

TEST(GrabPointFilter, LosesTheTrackAfterAGapAndRestartsOnTheNextMeasurement) {
  GrabFilterConfig cfg;
  cfg.max_gap_s = 0.3;
  GrabPointFilter f(cfg);
  f.update(0.0, Vec2(0.0, 1.5));
  f.update(0.033, Vec2(0.0, 1.5));
  EXPECT_TRUE(f.predict(0.2).has_value());
  EXPECT_FALSE(f.predict(0.34).has_value());
  EXPECT_EQ(f.update(1.0, Vec2(0.5, 1.9)), FilterUpdate::initialised);
  EXPECT_NEAR(f.predict(1.0)->position_m.y(), 1.9, 1e-12);
}

TEST(GrabPointFilter, RejectsOutOfOrderAndNonFiniteMeasurements) {
  GrabPointFilter f;
  f.update(1.0, Vec2(0.0, 1.5));
  EXPECT_EQ(f.update(0.9, Vec2(0.0, 1.5)), FilterUpdate::rejected_time);
  EXPECT_EQ(f.update(1.1, Vec2(std::nan(""), 1.5)), FilterUpdate::rejected_time);
  EXPECT_EQ(f.update(1.1, Vec2(0.0, 1.5)), FilterUpdate::accepted);
}

TEST(GrabPointFilter, ClampsThePredictionHorizon) {
  GrabFilterConfig cfg;
  cfg.max_prediction_s = 0.1;
  cfg.max_gap_s = 10.0;
  GrabPointFilter f(cfg);
  for (int k = 0; k < 60; ++k) f.update(k * kFrame_s, Vec2(0.5 * k * kFrame_s, 1.5));  // 0.5 m/s
  const double t_last = 59 * kFrame_s;
  const auto e = f.predict(t_last + 5.0);
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->time_s, t_last + 0.1, 1e-12);
  EXPECT_NEAR(e->position_m.x(), 0.5 * (t_last + 0.1), 0.005);
}

}  // namespace
}  // namespace tdh::vision
