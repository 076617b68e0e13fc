// The pipe's taper (PipeResult::taper_per_m) on rendered pairs: about zero
// with the model of the rig, about roll / baseline with one camera rolled in
// its mount since calibration (thesis 4.2.2), whichever camera it is.
#include "render_fixtures.hpp"

#include "tdh/vision/frames.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

namespace tdh::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

vision::StereoModel model_of(const World& w) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  return m;
}

World rolled(World w, bool right, double deg) {
  CameraSpec& c = right ? w.rig_spec.right : w.rig_spec.left;
  c.misalign_deg.z() += deg;
  w.rig = build_rig(w.rig_spec);
  return w;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Tapers of pipes hanging across the workspace (tilted up to 2 deg), seen by
// the rig of `seen` through the model of `calibrated`.
std::vector<double> tapers(const World& calibrated, const World& seen, int n, unsigned seed) {
  const vision::PipeLocator locator(model_of(calibrated));
  StereoRenderer r(seen, {}, seed);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> x(-0.35, 0.35), y(1.55, 1.95), tilt(-0.035, 0.035);
  std::vector<double> out;
  for (int i = 0; i < n; ++i) {
    WorldState s;
    s.true_joints = Joints{0.0, 1.3, -M_PI / 2};  // the arm back, out of the way
    s.pipes.push_back(testing::hanging_pipe(x(rng), y(rng), tilt(rng), tilt(rng)));
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult p = locator.locate(img.left, img.right, 0.0, 0.0);
    if (p.found() && std::isfinite(p.taper_per_m)) out.push_back(p.taper_per_m);
  }
  return out;
}

TEST(PipeTaper, ZeroWithTheRigsModelAndRollOverBaselineWithARolledCamera) {
  const World w = default_world();
  const std::vector<double> clean = tapers(w, w, 40, 3);
  ASSERT_GE(clean.size(), 30u);
  double worst = 0.0;
  for (double t : clean) worst = std::max(worst, std::abs(t));
  std::printf("unrolled: median %+.4f /m, worst %.4f /m over %zu pipes\n", median(clean), worst, clean.size());
  // Well inside health.taper's 1 % per metre.
  EXPECT_LT(worst, 0.004);
  for (bool right : {false, true}) {
    for (double deg : {0.3, 0.5, 1.0, 2.0}) {
      const std::vector<double> t = tapers(w, rolled(w, right, deg), 15, 5);
      ASSERT_GE(t.size(), 10u);
      const double m = median(t), expect = deg * kDeg / w.rig_spec.baseline_m;
      std::printf("%s rolled %.1f deg: median %+.4f /m over %zu pipes (roll / baseline %.4f)\n", right ? "right" : "left",
                  deg, m, t.size(), expect);
      // The same roll of the other camera tapers the other way.
      EXPECT_EQ(m > 0.0, right);
      EXPECT_GT(std::abs(m), 0.55 * expect);
      EXPECT_LT(std::abs(m), 1.2 * expect);
      EXPECT_GT(std::abs(m), 3.0 * worst);
    }
  }
}

}  // namespace
}  // namespace tdh::sim
