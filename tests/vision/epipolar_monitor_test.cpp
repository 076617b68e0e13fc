#include "tdh/vision/epipolar_monitor.hpp"

#include <gtest/gtest.h>

#include <random>

namespace tdh::vision {
namespace {

TEST(EpipolarMonitor, HealthyNoiseWithOccasionalOutliersStaysHealthy) {
  EpipolarMonitor m;
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.4, 0.2);
  for (int k = 0; k < 2000; ++k) {
    const double r = (k % 20 == 0) ? 25.0 : noise(rng);  // 5 % wild mismatches
    EXPECT_EQ(m.add(r), EpipolarChange::none) << k;
  }
  EXPECT_FALSE(m.status().degraded);
  EXPECT_NEAR(m.status().median_px, 0.4, 0.1);
  EXPECT_EQ(m.status().frames, 150u);
}

TEST(EpipolarMonitor, AKnockedCameraSetsDegradedAndHysteresisHoldsIt) {
  EpipolarMonitorConfig cfg;
  cfg.window_frames = 100;
  cfg.min_frames = 20;
  cfg.degrade_px = 2.0;
  cfg.recover_px = 1.2;
  EpipolarMonitor m(cfg);
  for (int k = 0; k < 100; ++k) m.add(0.5);
  int flagged_after = -1;
  for (int k = 0; k < 100; ++k) {
    if (m.add(3.0) == EpipolarChange::became_degraded) {
      flagged_after = k + 1;
      break;
    }
  }
  // The median of the window crosses 2 px once half of it is the new residual.
  EXPECT_EQ(flagged_after, 51);
  EXPECT_TRUE(m.status().degraded);
  // Between the thresholds: stays degraded.
  for (int k = 0; k < 200; ++k) EXPECT_EQ(m.add(1.6), EpipolarChange::none);
  EXPECT_TRUE(m.status().degraded);
  int recovered_after = -1;
  for (int k = 0; k < 200; ++k) {
    if (m.add(0.5) == EpipolarChange::recovered) {
      recovered_after = k + 1;
      break;
    }
  }
  EXPECT_EQ(recovered_after, 50);  // (0.5 + 1.6) / 2 < 1.2 at half the window
  EXPECT_FALSE(m.status().degraded);
}

TEST(EpipolarMonitor, GivesNoVerdictBeforeMinFramesAndIgnoresNaN) {
  EpipolarMonitorConfig cfg;
  cfg.min_frames = 10;
  EpipolarMonitor m(cfg);
  for (int k = 0; k < 9; ++k) EXPECT_EQ(m.add(9.0), EpipolarChange::none);
  EXPECT_EQ(m.add(std::nan("")), EpipolarChange::none);
  EXPECT_EQ(m.status().total, 9u);
  EXPECT_EQ(m.add(9.0), EpipolarChange::became_degraded);
  EXPECT_DOUBLE_EQ(m.status().median_px, 9.0);
  m.reset();
  EXPECT_FALSE(m.status().degraded);
  EXPECT_EQ(m.status().frames, 0u);
}

TEST(EpipolarMonitor, EwmaFollowsTheResidual) {
  EpipolarMonitorConfig cfg;
  cfg.ewma_alpha = 0.1;
  EpipolarMonitor m(cfg);
  m.add(1.0);
  EXPECT_DOUBLE_EQ(m.status().ewma_px, 1.0);
  m.add(2.0);
  EXPECT_DOUBLE_EQ(m.status().ewma_px, 1.1);
}

}  // namespace
}  // namespace tdh::vision
