// LED centroids on rendered images against the true projections of the LEDs
// (issue 5: within 0.1 px RMS on clean renders, 0.3 px with the default noise).
#include "render_fixtures.hpp"

#include "tdh/vision/detect_leds.hpp"
#include "tdh/vision/frames.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace tdh::sim {
namespace {

struct LedErrors {
  double rms_px = 0.0;
  double max_px = 0.0;
  int frames_matched = 0;
};

LedErrors measure(const RenderOptions& opts, int frames, unsigned seed) {
  const World w = default_world();
  StereoRenderer r(w, opts, seed);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d2(w.sweep.d2_m[0], w.sweep.d2_m[1]);
  std::uniform_real_distribution<double> t3(w.sweep.theta3_rad[0], w.sweep.theta3_rad[1]);
  std::uniform_real_distribution<double> t1(-0.3, 0.3);
  double sum2 = 0.0;
  int n = 0;
  LedErrors e;
  for (int f = 0; f < frames; ++f) {
    const Joints q{t1(rng), d2(rng), t3(rng)};
    const WorldState s = testing::led_state(w, q);
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(f));
    const vision::LedMatch m = vision::match_leds(vision::detect_leds(img.left), vision::detect_leds(img.right));
    if (!m.ok()) continue;
    ++e.frames_matched;
    for (const vision::LedPair& p : m.pairs) {
      const Vec3 p1 = vision::base_to_torso(q.theta1_rad, s.true_led_points_m[static_cast<std::size_t>(p.bar_index)]);
      const Vec2 tl = *vision::project(w.rig.left, p1);
      const Vec2 tr = *vision::project(w.rig.right, p1);
      for (const Vec2& err : {Vec2(p.left_px - tl), Vec2(p.right_px - tr)}) {
        sum2 += err.squaredNorm() / 2.0;  // per image coordinate
        e.max_px = std::max(e.max_px, err.norm());
        n += 1;
      }
    }
  }
  e.rms_px = n > 0 ? std::sqrt(sum2 / n) : 1e9;
  return e;
}

TEST(LedAccuracy, CleanRendersGiveCentroidsWithinATenthOfAPixelRms) {
  RenderOptions o;
  o.noise_sigma_dn = 0.0;
  const LedErrors e = measure(o, 120, 3);
  EXPECT_EQ(e.frames_matched, 120);
  EXPECT_LT(e.rms_px, 0.1);
  RecordProperty("rms_px", std::to_string(e.rms_px));
  std::printf("clean: rms %.4f px, max %.4f px\n", e.rms_px, e.max_px);
}

TEST(LedAccuracy, DefaultNoiseGivesCentroidsWithinThreeTenthsOfAPixelRms) {
  const LedErrors e = measure(RenderOptions{}, 120, 4);
  EXPECT_EQ(e.frames_matched, 120);
  EXPECT_LT(e.rms_px, 0.3);
  std::printf("default noise: rms %.4f px, max %.4f px\n", e.rms_px, e.max_px);
}

TEST(LedAccuracy, LedsOffGiveNoMatchAndAnOccludedLedIsRefused) {
  // Without the gripper marker, which is lit whenever the tool's LEDs are
  // not (gripper_marker_test.cpp).
  World w = default_world();
  w.marker.enabled = false;
  StereoRenderer r(w, {}, 5);
  const Joints q{0.0, 0.85, -1.5708};
  WorldState s = testing::led_state(w, q);
  s.leds_on = false;
  StereoPair img = r.render(s, 0);
  EXPECT_EQ(vision::match_leds(vision::detect_leds(img.left), vision::detect_leds(img.right)).status,
            vision::LedMatchStatus::no_leds);
  // Three LEDs visible out of four: the bar identity would be a guess.
  s.leds_on = true;
  s.true_led_points_m.pop_back();
  img = r.render(s, 1);
  EXPECT_EQ(vision::match_leds(vision::detect_leds(img.left), vision::detect_leds(img.right)).status,
            vision::LedMatchStatus::count_mismatch);
}

}  // namespace
}  // namespace tdh::sim
