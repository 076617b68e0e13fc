// A camera panned after the calibration (turned about its vertical axis):
// the epipolar rows still agree, so nothing in one pair shows it but the
// depth. The disparity is off by f tan(pan), the triangulated depth by about
// that share of the disparity, and with it the pipe's 3-D diameter, measured
// from its band width at that depth: a confident grab point 10-25 cm off
// unless the diameter check refuses it, from the first frame after the knock.
#include "knock_fixture.hpp"

#include "tdh/vision/pipe_locator.hpp"

#include <gtest/gtest.h>

#include <cstdio>

namespace tdh::vision {
namespace {

using namespace knock_testing;

struct Tally {
  int found = 0, wrong = 0, named = 0, total = 0;
  double worst_mm = 0.0;
  double named_diameter_sum_m = 0.0;  // the measured diameters of those named
};

Tally locate_panned(double pan_deg, int poses, double diameter_tolerance = PipeLocatorConfig{}.diameter_tolerance) {
  const sim::World w = sim::default_world();
  PipeLocatorConfig cfg;
  cfg.diameter_tolerance = diameter_tolerance;
  const PipeLocator locator(calibrated_model(w), cfg);
  const sim::StereoRenderer r(knocked(w, true, 1, pan_deg), sim::RenderOptions{}, 7);
  std::mt19937 rng(77);
  Tally t;
  for (int i = 0; i < poses; ++i) {
    const sim::WorldState s = random_scene(w, rng);
    const sim::StereoPair p = r.render(s, static_cast<std::uint64_t>(i + 1));
    const PipeResult res = locator.locate(p.left, p.right, s.true_joints.theta1_rad, 0.0);
    ++t.total;
    if (res.status == PipeStatus::wrong_diameter) {
      ++t.named;
      t.named_diameter_sum_m += res.diameter_m;
    }
    if (!res.found()) continue;
    ++t.found;
    const double e = 1e3 * (res.grab_point_m - s.pipes[0].grab_point_m).norm();
    t.worst_mm = std::max(t.worst_mm, e);
    if (e > 15.0) ++t.wrong;
  }
  std::printf("right camera panned %.1f deg, diameter tolerance %.2f: %d of %d found (worst %.1f mm, %d more than 15 mm off), "
              "%d refused as a pipe of another diameter (mean %.1f mm)\n",
              pan_deg, diameter_tolerance, t.found, t.total, t.worst_mm, t.wrong, t.named,
              t.named > 0 ? 1e3 * t.named_diameter_sum_m / t.named : 0.0);
  return t;
}

TEST(PipePan, WithTheRigAsCalibratedThePipesAreFoundAtTheirTrueDiameter) {
  const Tally t = locate_panned(0.0, 30);
  EXPECT_GE(t.found, 24);  // measured: 26 of 30 (the default world's stands beside some)
  EXPECT_EQ(t.wrong, 0);
}

// A pan of 1.5 or 2 degrees either way: every such result is refused by its
// 3-D diameter (more than diameter_tolerance, 6 %, off the job's) and none
// is published. Measured: 0 of 30 found at each, 17-30 refused as a pipe of
// another diameter with the measured size in the reason (83-87 mm on
// average for the 73 mm pipe; the rest as pairs of other bands that fail
// the check). With the
// tolerance at 12 %, as it was, a 1.5 deg pan gives confident grab points
// 10 cm and more off.
TEST(PipePan, APanOfOneAndAHalfOrTwoDegreesIsRefusedByTheDiameterNeverAWrongGrabPoint) {
  for (const double pan : {1.5, -1.5, 2.0, -2.0}) {
    const Tally t = locate_panned(pan, 30);
    EXPECT_EQ(t.found, 0) << pan << " deg";
    EXPECT_GE(t.named, 12) << pan << " deg";
  }
  int wrong_loose = 0;
  for (const double pan : {1.5, -1.5}) wrong_loose += locate_panned(pan, 30, 0.12).wrong;
  EXPECT_GE(wrong_loose, 10);
}

}  // namespace
}  // namespace tdh::vision
