// The knock cue (stereo_consistency.hpp): the epipolar residual of scene
// points matched without the constraint, on synthetic pairs with a known
// shift and on rendered pairs where one camera of the true rig has been
// turned after the model was taken from it.
#include "knock_fixture.hpp"

#include "tdh/vision/stereo_consistency.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace tdh::vision {
namespace {

using namespace knock_testing;

// A parallel rig on a common image plane: the epipolar lines are the rows,
// so a right image shifted down by s px has the residual +s everywhere.
StereoModel parallel_model() {
  StereoModel m;
  m.method = ModelMethod::refined;
  m.image = {640, 480};
  m.right.t = Vec3(-0.53, 0.0, 0.0);
  return m;
}

// Smooth random texture over the whole image (8-bit, most of the range).
cv::Mat texture(unsigned seed) {
  cv::Mat noise(480, 640, CV_32F);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  cv::Mat out;
  cv::normalize(noise, out, 20, 235, cv::NORM_MINMAX, CV_8U);
  return out;
}

// The right image of a point at left (x, y): (x - disparity, y + down) for
// a constant disparity, or rotated about the image centre by roll_rad.
cv::Mat right_view(const cv::Mat& left, double disparity_px, double down_px, double roll_rad = 0.0) {
  cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(319.5f, 239.5f), -roll_rad * 180.0 / M_PI, 1.0);
  M.at<double>(0, 2) -= disparity_px;
  M.at<double>(1, 2) += down_px;
  cv::Mat out;
  cv::warpAffine(left, out, M, left.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  return out;
}

TEST(StereoConsistency, KnownVerticalShiftIsMeasuredToAFewHundredthsOfAPixel) {
  const StereoConsistencyCheck check(parallel_model());
  const cv::Mat l = texture(3);
  for (const double down : {0.0, 0.4, -1.3, 4.6}) {
    const StereoConsistency c = check.measure(l, right_view(l, 40.0, down));
    ASSERT_TRUE(c.has_verdict()) << c.reason;
    EXPECT_GT(c.agreeing, 100);
    EXPECT_GE(c.cells_covered, 46);  // of the 8 x 6 grid
    // Measured: within 0.02 px of the shift, spread 0.01-0.03 px.
    EXPECT_NEAR(c.median_signed_px, down, 0.05) << "shift " << down;
    EXPECT_NEAR(c.median_abs_px, std::abs(down), 0.05);
    EXPECT_LT(c.spread_px, 0.1);
    // The field's offset is that of a tilt, f (1 + y^2) angle: a plain shift
    // of the image is fitted by an offset a few percent smaller.
    EXPECT_NEAR(c.field_offset_px, down, 0.05 + 0.04 * std::abs(down));
  }
}

TEST(StereoConsistency, LinearModelGivesTheSameResidualAsTheRefinedOne) {
  // The same rig as a DLT (thesis eq. 3-7): H = K [R | t] scaled so that
  // H(2,3) = 1, here with the camera centres 2 m behind the origin so that
  // the scale is defined.
  StereoModel m = parallel_model();
  m.left.t = Vec3(0.0, 0.0, 2.0);
  m.right.t = Vec3(-0.53, 0.0, 2.0);
  StereoModel dlt;
  dlt.method = ModelMethod::dlt;
  dlt.image = m.image;
  dlt.H_left = m.left.projection_matrix() / m.left.projection_matrix()(2, 3);
  dlt.H_right = m.right.projection_matrix() / m.right.projection_matrix()(2, 3);
  const cv::Mat l = texture(7);
  const cv::Mat r = right_view(l, 60.0, -0.7);
  const StereoConsistency a = StereoConsistencyCheck(m).measure(l, r);
  const StereoConsistency b = StereoConsistencyCheck(dlt).measure(l, r);
  ASSERT_TRUE(a.has_verdict()) << a.reason;
  ASSERT_TRUE(b.has_verdict()) << b.reason;
  EXPECT_NEAR(a.median_signed_px, -0.7, 0.05);
  EXPECT_NEAR(b.median_signed_px, a.median_signed_px, 1e-6);
  EXPECT_EQ(b.agreeing, a.agreeing);
}

TEST(StereoConsistency, ShiftBeyondTheBandGivesNoVerdictRatherThanASmallResidual) {
  StereoConsistencyConfig cfg;
  cfg.band_half_width_px = 12.0;
  const StereoConsistencyCheck check(parallel_model(), cfg);
  const cv::Mat l = texture(4);
  const StereoConsistency c = check.measure(l, right_view(l, 40.0, 20.0));
  EXPECT_FALSE(c.has_verdict()) << "median " << c.median_signed_px << " over " << c.agreeing;
}

TEST(StereoConsistency, RollShowsAsAFieldLinearInTheColumn) {
  const StereoConsistencyCheck check(parallel_model());
  const cv::Mat l = texture(5);
  const double roll = 0.5 * M_PI / 180.0;
  const StereoConsistency c = check.measure(l, right_view(l, 40.0, 0.0, roll));
  ASSERT_TRUE(c.has_verdict()) << c.reason;
  // The right image turned by +0.5 deg (clockwise on screen): a point right
  // of the centre moves down, one left of it up. The signed median stays
  // near zero, the median |d| is about the mean |column| x angle, and the
  // field's slopes (px per focal length of column) add up to f x angle.
  EXPECT_NEAR(c.median_signed_px, 0.0, 0.5);
  EXPECT_GT(c.median_abs_px, 1.0);
  EXPECT_NEAR(c.field_slope_px, 875.0 * roll, 0.5);
}

TEST(StereoConsistency, UniformPairHasNoVerdictBecauseNothingIsTextured) {
  const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(128));
  const StereoConsistency c = measure_stereo_consistency(grey, grey, parallel_model());
  EXPECT_FALSE(c.has_verdict());
  EXPECT_EQ(c.status, ConsistencyStatus::few_corners);
  EXPECT_EQ(c.reason, "too few textured points: 0 of 8 needed");
}

TEST(StereoConsistency, RenderedBackdropAloneHasNoVerdictAndSaysWhy) {
  // The default world's sky with its vignetting and sensor noise, nothing
  // in front of it: noise corners, none of which matches.
  sim::World w = sim::default_world();
  sim::RenderOptions ro;
  ro.draw_rig_clutter = false;
  const sim::StereoRenderer r(w, ro, 5);
  const sim::StereoPair p = r.render(sim::WorldState{}, 1);
  const StereoConsistency c = StereoConsistencyCheck(calibrated_model(w)).measure(p.left, p.right);
  EXPECT_FALSE(c.has_verdict());
  EXPECT_EQ(c.matched, 0);
  EXPECT_NE(c.reason.find("too few"), std::string::npos) << c.reason;
}

TEST(StereoConsistency, RefusesImagesOfAnotherSizeOrType) {
  const StereoConsistencyCheck check(parallel_model());
  const cv::Mat l = texture(6);
  cv::Mat small;
  cv::resize(l, small, cv::Size(320, 240));
  StereoConsistency c = check.measure(l, small);
  EXPECT_EQ(c.status, ConsistencyStatus::bad_input);
  EXPECT_EQ(c.reason, "right image is 320x240, the model's is 640x480");
  cv::Mat colour;
  cv::cvtColor(l, colour, cv::COLOR_GRAY2BGR);
  c = check.measure(colour, l);
  EXPECT_EQ(c.reason, "left image is not 8-bit mono");
  c = check.measure(cv::Mat(), l);
  EXPECT_EQ(c.reason, "left image is empty");
}

// Rendered scenes: ten random poses of the well-centre area in a scenario.
struct Scenario {
  sim::World world;
  sim::RenderOptions render;
  std::vector<sim::WorldState> scenes;
};

Scenario load(const std::string& name, int poses = 10) {
  Scenario s;
  s.world = name == "default" ? sim::default_world() : sim::load_world(scenario(name));
  s.render = name == "default" ? sim::RenderOptions{} : sim::load_render_options(scenario(name));
  std::mt19937 rng(2026);
  for (int i = 0; i < poses; ++i) s.scenes.push_back(random_scene(s.world, rng));
  return s;
}

// The per-frame verdicts of a scenario's scenes rendered through `truth`.
std::vector<StereoConsistency> measure_all(const Scenario& s, const sim::World& truth) {
  const StereoConsistencyCheck check(calibrated_model(s.world));
  const sim::StereoRenderer r(truth, s.render, 7);
  std::vector<StereoConsistency> out;
  for (std::size_t i = 0; i < s.scenes.size(); ++i) {
    const sim::StereoPair p = r.render(s.scenes[i], i + 1);
    out.push_back(check.measure(p.left, p.right));
  }
  return out;
}

int verdicts(const std::vector<StereoConsistency>& v) {
  int n = 0;
  for (const auto& c : v) n += c.has_verdict() ? 1 : 0;
  return n;
}

void expect_tilt_seen(const Scenario& s, const char* name) {
  const std::vector<StereoConsistency> base = measure_all(s, s.world);
  // Measured (10 poses): stains_paint 5 verdicts, median |d| 0.28-0.70 px.
  EXPECT_GE(verdicts(base), 3) << name;
  for (const auto& c : base) {
    if (c.has_verdict()) {
      EXPECT_LT(c.median_abs_px, 1.0) << name;
    }
  }
  // 0.3 deg of tilt: 875 tan(0.3 deg) = 4.6 px, + for the left camera (its
  // image moves up, so the line of a left point moves up and the right
  // match lies below it), - for the right one.
  for (const bool right : {false, true}) {
    const std::vector<StereoConsistency> k = measure_all(s, knocked(s.world, right, 0, 0.3));
    EXPECT_GE(verdicts(k), 2) << name;
    for (const auto& c : k) {
      if (!c.has_verdict()) continue;
      EXPECT_NEAR(c.median_signed_px, right ? -4.6 : 4.6, 0.6) << name << (right ? " right" : " left");
    }
  }
}

TEST(StereoConsistencyRendered, StainedDeckTiltOfEitherCameraByAThirdOfADegreeShows) {
  expect_tilt_seen(load("field/stains_paint"), "field/stains_paint");
}

TEST(StereoConsistencyRendered, StormTiltOfEitherCameraByAThirdOfADegreeShows) {
  expect_tilt_seen(load("field/storm"), "field/storm");
}

// A roll moves a point across the line by its column x angle: the field's
// slope is f x angle (15.3 px for 1 deg), whichever camera turned, while
// the median |d| grows only as the mean |column| does.
TEST(StereoConsistencyRendered, StormRollOfOneDegreeShowsInTheFieldSlope) {
  const Scenario s = load("field/storm");
  for (const bool right : {false, true}) {
    const std::vector<StereoConsistency> k = measure_all(s, knocked(s.world, right, 2, 1.0));
    // Measured (20 poses): 11-17 verdicts, |slope| 14.3-15.7 px.
    EXPECT_GE(verdicts(k), 4);
    std::vector<double> slopes;
    for (const auto& c : k) {
      if (c.has_verdict()) slopes.push_back(std::abs(c.field_slope_px));
    }
    std::sort(slopes.begin(), slopes.end());
    ASSERT_FALSE(slopes.empty());
    EXPECT_NEAR(slopes[slopes.size() / 2], 15.3, 3.0) << (right ? "right" : "left");
  }
}

// A pan changes disparity, which the epipolar constraint does not see: its
// across-line part is the saddle x y angle / f. Measured on the storm deck
// (20 poses): median |d| 0.2-0.4 px for pans of 0.3 to 2 deg of either
// camera, the unknocked 0.22 px. This cue does not see pans.
TEST(StereoConsistencyRendered, StormPanOfTwoDegreesStaysAtTheUnknockedResidual) {
  const Scenario s = load("field/storm");
  const std::vector<StereoConsistency> k = measure_all(s, knocked(s.world, true, 1, 2.0));
  EXPECT_GE(verdicts(k), 4);
  for (const auto& c : k) {
    if (c.has_verdict()) {
      EXPECT_LT(c.median_abs_px, 1.0);
    }
  }
}

}  // namespace
}  // namespace tdh::vision

namespace tdh::vision {
namespace {

// The default world (sky backdrop, vertical pipes, repeated fingers) has few
// corners that are points of the scene: the cue must stay silent there, with
// a reason, rather than vote "knocked" on the calibrated rig.
TEST(StereoConsistencyRendered, DefaultWorldNeverVotesKnockedOnTheCalibratedRig) {
  const Scenario s = load("default");
  for (const StereoConsistency& c : measure_all(s, s.world)) {
    if (c.has_verdict()) {
      EXPECT_LT(c.median_abs_px, 2.0);
    } else {
      EXPECT_FALSE(c.reason.empty());
    }
  }
}

}  // namespace
}  // namespace tdh::vision
