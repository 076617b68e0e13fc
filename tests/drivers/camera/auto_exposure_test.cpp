// The auto-exposure controller against a linear sensor model: the deck's
// level is k * exposure_us * 10^(gain/20), clipped at 255, and highlights
// (a wet pipe, a floodlight) at twice the deck clip first.
#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/camera/auto_exposure.hpp"
#include "tdh/drivers/camera/source_config.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace {

using namespace tdh::drivers::camera;

struct Sensor {
  double k = 0.011;  // DN per us at 0 dB: 110 DN at 10 ms
  double highlight = 2.0;
  double pipe = 0.0;  // the pipe's level as a share of the deck's (0: no pipe found)
  ExposureMeasure take(const ExposureSetting& s, double t) const {
    ExposureMeasure m;
    m.capture_time_s = t;
    m.left = m.right = s;
    const double b = k * s.exposure_us * std::pow(10.0, s.gain_db / 20.0);
    m.level_dn[0] = m.level_dn[1] = std::min(255.0, b);
    m.saturated[0] = m.saturated[1] = b * highlight >= 250.0 ? 0.25 : 0.0;
    if (pipe > 0.0) m.pipe_contrast_dn = (1.0 - pipe) * m.level_dn[0];
    return m;
  }
};

AutoExposureConfig enabled() {
  AutoExposureConfig c;
  c.enabled = true;
  c.target_level_dn = 110.0;
  c.tolerance_dn = 15.0;
  c.min_exposure_us = 100.0;
  c.max_exposure_us = 20000.0;
  c.max_gain_db = 12.0;
  c.max_step = 2.0;
  c.interval_s = 0.2;
  return c;
}

// Runs the loop at 30 Hz on the sensor until it holds on target; returns
// the changes made, -1 if it did not settle within `seconds`.
int settle(AutoExposure& ae, const Sensor& s, double seconds, double* t_end = nullptr) {
  int changes = 0;
  for (double t = 0.0; t < seconds; t += 1.0 / 30.0) {
    if (ae.update(s.take(ae.setting(), t))) ++changes;
    if (ae.holding() == "on target") {
      if (t_end) *t_end = t;
      return changes;
    }
  }
  return -1;
}

double level(const Sensor& s, const ExposureSetting& e) { return s.take(e, 0).level_dn[0]; }

TEST(AutoExposure, FromTooDarkItBrightensInBoundedStepsToTheTarget) {
  const Sensor s;
  AutoExposure ae(enabled(), {500.0, 0.0});  // 5.5 DN
  double t = 0.0;
  const int changes = settle(ae, s, 10.0, &t);
  ASSERT_GT(changes, 0);
  // Steps of at most x2: 500 -> 1000 -> ... -> 8000, then on to 110 DN.
  EXPECT_LE(changes, 6);
  EXPECT_NEAR(level(s, ae.setting()), 110.0, 15.0);
  EXPECT_DOUBLE_EQ(ae.setting().gain_db, 0.0);  // exposure time first
  EXPECT_GE(t, 0.2 * (changes - 1));            // never two changes within interval_s
}

TEST(AutoExposure, FromClippedItDarkensUntilNoHighlightClips) {
  const Sensor s;
  AutoExposure ae(enabled(), {20000.0, 6.0});  // 255 DN, clipped
  ASSERT_GT(settle(ae, s, 10.0), 0);
  const ExposureMeasure m = s.take(ae.setting(), 0);
  EXPECT_NEAR(m.level_dn[0], 110.0, 15.0);
  EXPECT_DOUBLE_EQ(m.saturated[0], 0.0);
  EXPECT_DOUBLE_EQ(ae.setting().gain_db, 0.0);  // gain taken back first
}

TEST(AutoExposure, AtTheLongestExposureItAddsGainUpToItsLimit) {
  Sensor dim;
  dim.k = 0.0022;  // 44 DN at 20 ms: needs 8 dB
  AutoExposure ae(enabled(), {10000.0, 0.0});
  ASSERT_GT(settle(ae, dim, 10.0), 0);
  EXPECT_DOUBLE_EQ(ae.setting().exposure_us, 20000.0);
  EXPECT_NEAR(ae.setting().gain_db, 20.0 * std::log10(110.0 / 44.0), 1.5);
  // Darker still: gain stops at max_gain_db and the loop holds there.
  Sensor night;
  night.k = 0.0005;
  AutoExposure an(enabled(), {10000.0, 0.0});
  for (double t = 0.0; t < 10.0; t += 1.0 / 30.0) (void)an.update(night.take(an.setting(), t));
  EXPECT_DOUBLE_EQ(an.setting().exposure_us, 20000.0);
  EXPECT_DOUBLE_EQ(an.setting().gain_db, 12.0);
  EXPECT_EQ(an.holding(), "at limit");
}

TEST(AutoExposure, OnlyImagesTakenWithTheLastSettingsAreJudged) {
  const Sensor s;
  AutoExposure ae(enabled(), {1000.0, 0.0});
  auto first = ae.update(s.take({1000.0, 0.0}, 0.0));
  ASSERT_TRUE(first.has_value());
  EXPECT_DOUBLE_EQ(first->exposure_us, 2000.0);
  // Images still taken at 1000 us (in flight): no second step on them.
  for (double t = 0.3; t < 0.9; t += 0.1) {
    EXPECT_FALSE(ae.update(s.take({1000.0, 0.0}, t)).has_value());
    EXPECT_EQ(ae.holding(), "settling");
  }
  // One camera took it, the other not yet: still settling.
  ExposureMeasure half = s.take({2000.0, 0.0}, 0.95);
  half.right = {1000.0, 0.0};
  EXPECT_FALSE(ae.update(half).has_value());
  EXPECT_EQ(ae.holding(), "settling");
  EXPECT_TRUE(ae.update(s.take({2000.0, 0.0}, 0.96)).has_value());
}

TEST(AutoExposure, ACameraThatRoundsTheSettingIsFollowedAfterTheSettleTimeout) {
  const Sensor s;
  AutoExposure ae(enabled(), {1000.0, 0.0});
  ASSERT_TRUE(ae.update(s.take({1000.0, 0.0}, 0.0)).has_value());  // asks 2000
  // The cameras take 1800 (their step): after settle_timeout_s that is the start.
  EXPECT_FALSE(ae.update(s.take({1800.0, 0.0}, 0.1)).has_value());
  const auto next = ae.update(s.take({1800.0, 0.0}, 1.2));
  ASSERT_TRUE(next.has_value());
  EXPECT_DOUBLE_EQ(next->exposure_us, 3600.0);
}

TEST(AutoExposure, DisabledOrOnTargetChangesNothing) {
  const Sensor s;
  AutoExposureConfig off = enabled();
  off.enabled = false;
  AutoExposure a(off, {500.0, 0.0});
  EXPECT_FALSE(a.update(s.take({500.0, 0.0}, 0.0)).has_value());
  EXPECT_EQ(a.holding(), "disabled");
  AutoExposure b(enabled(), {10500.0, 0.0});  // 115.5 DN
  for (double t = 0.0; t < 2.0; t += 0.1) EXPECT_FALSE(b.update(s.take(b.setting(), t)).has_value());
  EXPECT_EQ(b.holding(), "on target");
}

TEST(AutoExposure, AFloodlightNearClippingStopsItBrighteningADarkDeck) {
  Sensor s;
  s.highlight = 20.0;  // a floodlight in view at 20x the deck
  AutoExposure ae(enabled(), {1000.0, 0.0});  // deck 11 DN, floodlight 220 DN
  ExposureMeasure m = s.take({1000.0, 0.0}, 0.0);
  m.saturated[0] = m.saturated[1] = 0.015;  // above half of max_saturated: near clipping
  EXPECT_FALSE(ae.update(m).has_value());
  EXPECT_EQ(ae.holding(), "clipped");
}

// Runs the loop at 30 Hz for `seconds`; returns the changes made.
int run_for(AutoExposure& ae, const Sensor& s, double seconds) {
  int changes = 0;
  for (double t = 0.0; t < seconds; t += 1.0 / 30.0) {
    if (ae.update(s.take(ae.setting(), t))) ++changes;
  }
  return changes;
}

TEST(AutoExposure, ALightPipeOnADeckAtItsTargetIsBroughtUpToTheContrastFloor) {
  Sensor s;
  s.highlight = 1.0;
  s.pipe = 0.85;  // a new or painted pipe at 85 % of the deck: 16.5 DN at the deck's target
  AutoExposure ae(enabled(), {10000.0, 0.0});  // deck 110 DN: on target by the deck alone
  EXPECT_GT(run_for(ae, s, 5.0), 0);
  const double deck = level(s, ae.setting());
  EXPECT_GE((1.0 - s.pipe) * deck, 20.0 - 0.5) << deck;  // the pipe now stands out by the floor
  EXPECT_LE(deck, 200.0);
  // And it stays: the deck's target (110 +- 15) would take the pipe back under the floor.
  EXPECT_EQ(run_for(ae, s, 3.0), 0);
  EXPECT_EQ(ae.holding(), "pipe contrast");

  // Without a pipe in view the deck's target rules again.
  s.pipe = 0.0;
  EXPECT_GT(run_for(ae, s, 5.0), 0);
  EXPECT_NEAR(level(s, ae.setting()), 110.0, 15.0);
}

TEST(AutoExposure, AFaintPipeNeverTakesTheDeckAboveItsCeiling) {
  Sensor s;
  s.highlight = 1.0;
  s.pipe = 0.95;  // 5.5 DN at the target: the floor would need the deck at 400 DN
  AutoExposure ae(enabled(), {10000.0, 0.0});
  run_for(ae, s, 10.0);
  const double deck = level(s, ae.setting());
  EXPECT_LE(deck, 200.0 + 0.5);
  EXPECT_GE(deck, 180.0);
  EXPECT_EQ(run_for(ae, s, 3.0), 0);

  // Off with min_pipe_contrast_dn 0: the deck's target alone.
  AutoExposureConfig c = enabled();
  c.min_pipe_contrast_dn = 0.0;
  AutoExposure off(c, {10000.0, 0.0});
  EXPECT_EQ(run_for(off, s, 3.0), 0);
  EXPECT_EQ(off.holding(), "on target");
}

std::string error_of(const std::string& auto_exposure) {
  try {
    const auto r = tdh::config::YamlReader::load_string(
        "camera:\n  source: gige\n  gige:\n    left: {address: 127.0.0.1}\n    right: {address: 127.0.0.2}\n"
        "    exposure_limits_us: [20, 30000]\n    gain_limits: [0, 10]\n    auto_exposure: " +
            auto_exposure + "\n",
        "vision.yaml");
    parse_camera_config(r.child("camera"));
  } catch (const tdh::config::ConfigError& e) {
    return e.what();
  }
  return "no error";
}

TEST(AutoExposureConfig, ParsesAndNamesTheBadKey) {
  const auto r = tdh::config::YamlReader::load_string(R"(
camera:
  source: gige
  gige:
    left: {address: 127.0.0.1}
    right: {address: 127.0.0.2}
    auto_exposure: {enabled: true, target_level_dn: 90, tolerance_dn: 10, exposure_range_us: [200, 15000],
                    max_gain_db: 6, max_step: 1.5, interval_s: 0.5, max_saturated: 0.05}
)",
                                                      "vision.yaml");
  const AutoExposureConfig a = parse_camera_config(r.child("camera")).gige.auto_exposure;
  EXPECT_TRUE(a.enabled);
  EXPECT_DOUBLE_EQ(a.target_level_dn, 90.0);
  EXPECT_DOUBLE_EQ(a.tolerance_dn, 10.0);
  EXPECT_DOUBLE_EQ(a.min_exposure_us, 200.0);
  EXPECT_DOUBLE_EQ(a.max_exposure_us, 15000.0);
  EXPECT_DOUBLE_EQ(a.max_gain_db, 6.0);
  EXPECT_DOUBLE_EQ(a.max_step, 1.5);
  EXPECT_DOUBLE_EQ(a.interval_s, 0.5);
  EXPECT_DOUBLE_EQ(a.max_saturated, 0.05);

  EXPECT_NE(error_of("{target_level_dn: 300}").find("camera.gige.auto_exposure.target_level_dn"), std::string::npos);
  EXPECT_NE(error_of("{target_level_dn: 230, tolerance_dn: 25}").find("camera.gige.auto_exposure.tolerance_dn"),
            std::string::npos);
  // Beyond the camera's exposure limits of the same section.
  EXPECT_NE(error_of("{exposure_range_us: [10, 30000]}").find("camera.gige.auto_exposure.exposure_range_us"),
            std::string::npos);
  EXPECT_NE(error_of("{exposure_range_us: [5000, 1000]}").find("camera.gige.auto_exposure.exposure_range_us"),
            std::string::npos);
  EXPECT_NE(error_of("{max_gain_db: 12}").find("camera.gige.auto_exposure.max_gain_db"), std::string::npos);
  EXPECT_NE(error_of("{max_step: 1}").find("camera.gige.auto_exposure.max_step"), std::string::npos);
  EXPECT_NE(error_of("{max_level_dn: 100}").find("camera.gige.auto_exposure.max_level_dn"), std::string::npos);
  EXPECT_NE(error_of("{min_pipe_contrast_dn: -1}").find("camera.gige.auto_exposure.min_pipe_contrast_dn"),
            std::string::npos);
  EXPECT_NE(error_of("{interval_s: 0}").find("camera.gige.auto_exposure.interval_s"), std::string::npos);
  EXPECT_NE(error_of("{enabled: maybe}").find("camera.gige.auto_exposure.enabled"), std::string::npos);
  EXPECT_NE(error_of("{target_level: 100}").find("target_level"), std::string::npos);
}

}  // namespace
