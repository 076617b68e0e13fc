#include "tdh/vision/drift_monitor.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace tdh::vision;

namespace {
DriftMonitorConfig cfg() { return {.window = 10, .min_samples = 5, .degrade = 0.05, .recover = 0.03}; }
}  // namespace

TEST(DriftMonitor, NoVerdictBeforeMinSamples) {
  DriftMonitor m(cfg(), 1.0);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(m.add(1.2), DriftChange::none);
  EXPECT_FALSE(m.status().drifted);
  EXPECT_EQ(m.add(1.2), DriftChange::became_drifted);
  EXPECT_NEAR(m.status().median, 1.2, 1e-12);
}

TEST(DriftMonitor, NoiseAroundTheExpectedValueIsNotDrift) {
  DriftMonitor m(cfg(), 1.0);
  // +8 %, -7 %, 0 in turn: two of three samples beyond the threshold, the median on the expected value.
  const double noise[] = {1.08, 0.93, 1.0};
  for (int i = 0; i < 100; ++i) EXPECT_EQ(m.add(noise[i % 3]), DriftChange::none) << i;
  EXPECT_FALSE(m.status().drifted);
}

TEST(DriftMonitor, OneWrongSampleInThreeDoesNotFlag) {
  DriftMonitor m(cfg(), 1.0);
  for (int i = 0; i < 30; ++i) m.add(i % 3 == 0 ? 1.5 : 1.0);
  EXPECT_FALSE(m.status().drifted);
}

TEST(DriftMonitor, ABiasOfEitherSignFlagsAndRecoversWithHysteresis) {
  DriftMonitor m(cfg(), 1.0);
  for (int i = 0; i < 10; ++i) m.add(1.0);
  int flagged_after = -1;
  for (int i = 0; i < 10 && flagged_after < 0; ++i)
    if (m.add(0.94) == DriftChange::became_drifted) flagged_after = i + 1;
  EXPECT_EQ(flagged_after, 6);  // 6 of 10 biased: both middle values are 0.94
  // Between recover and degrade: stays flagged.
  for (int i = 0; i < 20; ++i) EXPECT_EQ(m.add(0.96), DriftChange::none);
  EXPECT_TRUE(m.status().drifted);
  // 5 of 10 at 1.0: the median is (0.96 + 1.0) / 2, 2 % off, under recover.
  int recovered_after = -1;
  for (int i = 0; i < 20 && recovered_after < 0; ++i)
    if (m.add(1.0) == DriftChange::recovered) recovered_after = i + 1;
  EXPECT_EQ(recovered_after, 5);
}

TEST(DriftMonitor, NonFiniteIgnoredAndNewExpectedStartsAgain) {
  DriftMonitor m(cfg(), 1.0);
  for (int i = 0; i < 10; ++i) m.add(1.1);
  EXPECT_TRUE(m.status().drifted);
  EXPECT_EQ(m.add(NAN), DriftChange::none);
  EXPECT_EQ(m.status().samples, 10u);
  m.set_expected(1.1);
  EXPECT_FALSE(m.status().drifted);
  EXPECT_EQ(m.status().samples, 0u);
  EXPECT_TRUE(std::isnan(m.status().median));
}

TEST(DriftMonitor, RejectsInconsistentConfig) {
  EXPECT_THROW(DriftMonitor({.window = 5, .min_samples = 6}, 1.0), std::invalid_argument);
  EXPECT_THROW(DriftMonitor({.window = 5, .min_samples = 2, .degrade = 0.01, .recover = 0.02}, 1.0),
               std::invalid_argument);
}
