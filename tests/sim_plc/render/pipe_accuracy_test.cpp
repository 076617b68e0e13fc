// Pipe localisation on rendered images against the world's truth (issue 5):
// over 500 random pipe poses in the workspace, mean grab-point error under
// 1 cm and max under 3 cm with the true model; zero found pipes over 200
// frames of clutter without a pipe; bad input refused with a reason.
#include "render_fixtures.hpp"

#include "tdh/vision/pipe_locator.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <random>

namespace tdh::sim {
namespace {

vision::StereoModel true_model(const World& w) {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  return m;
}

// A pipe ahead of the torso: lateral and forward offsets in the turned frame.
PipeState pipe_ahead(double theta1, double lateral, double forward, double tilt_x, double tilt_y) {
  const double c = std::cos(theta1), s = std::sin(theta1);
  return testing::hanging_pipe(lateral * c - forward * s, lateral * s + forward * c, tilt_x, tilt_y);
}

class PipeAccuracy : public ::testing::Test {
 protected:
  World world = default_world();
  vision::PipeLocator locator{true_model(world)};
};

TEST_F(PipeAccuracy, FiveHundredRandomPosesGrabWithinOneCentimetreOnAverageAndThreeAtWorst) {
  StereoRenderer r(world, {}, 11);
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> lat(-0.45, 0.45), fwd(1.5, 2.0), tilt(-0.05, 0.05), t1(-0.25, 0.1);
  const std::vector<ClutterPipe> racked = default_racked_pipes();
  double sum = 0.0, worst = 0.0;
  int found = 0;
  const int n = 500;
  for (int i = 0; i < n; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = t1(rng);
    const double l = lat(rng), f = fwd(rng), tx = tilt(rng), ty = tilt(rng);
    s.pipes.push_back(pipe_ahead(s.true_joints.theta1_rad, l, f, tx, ty));
    s.racked = racked;
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    if (!res.found()) {
      // A miss is "no pipe" with a reason (the pipe in front of equally dark
      // clutter, or cut by the image border), never a wrong grab point; it
      // must stay rare. Low-confidence axes are refused the same way.
      EXPECT_FALSE(res.reason.empty());
      continue;
    }
    ++found;
    const double e = (res.grab_point_m - s.pipes[0].grab_point_m).norm();
    sum += e;
    worst = std::max(worst, e);
    if (e > 0.02) {
      std::printf("pose %d: error %.1f mm, theta1 %.3f lateral %.3f forward %.3f, points %ld, diameter %.4f, conf %.2f\n",
                  i, e * 1e3, s.true_joints.theta1_rad, l, f, res.points, res.diameter_m, res.confidence);
    }
  }
  EXPECT_GE(found, n * 93 / 100);  // measured: 474 of 500 (misses are refusals with a reason)
  ASSERT_GT(found, 0);
  const double mean = sum / found;
  std::printf("grab point error over %d of %d poses: mean %.2f mm, max %.2f mm\n", found, n, mean * 1e3, worst * 1e3);
  EXPECT_LT(mean, 0.01);
  EXPECT_LT(worst, 0.03);
}

TEST_F(PipeAccuracy, TwoHundredClutterFramesWithoutAPipeFindNothing) {
  StereoRenderer r(world, {}, 12);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> t1(-0.6, 0.3);
  std::vector<ClutterPipe> racked = default_racked_pipes();
  // Some racked pipes stand nearer, inside the plausible depth range but of
  // another diameter: only the 3-D diameter check can tell.
  for (double x : {-0.35, 0.3}) {
    ClutterPipe c;
    c.segment.bottom_m = Vec3(x, 1.8, -3.0);
    c.segment.diameter_m = 0.127;
    c.segment.albedo = 0.12;
    racked.push_back(c);
  }
  int found = 0;
  for (int i = 0; i < 200; ++i) {
    WorldState s;
    s.true_joints.theta1_rad = t1(rng);
    s.racked = racked;
    if (i % 4 == 0) {  // the LED tool's dark plate in view too
      s = testing::led_state(world, {s.true_joints.theta1_rad, 0.8, -1.5708});
      s.racked = racked;
    }
    const StereoPair img = r.render(s, static_cast<std::uint64_t>(i));
    const vision::PipeResult res = locator.locate(img.left, img.right, s.true_joints.theta1_rad, 0.0);
    if (res.found()) {
      ++found;
      ADD_FAILURE() << "frame " << i << ": pipe found at " << res.grab_point_m.transpose() << " diameter "
                    << res.diameter_m;
    } else {
      EXPECT_FALSE(res.reason.empty());
    }
  }
  EXPECT_EQ(found, 0);
}

TEST_F(PipeAccuracy, BadInputIsConvertedOrRefusedWithAReason) {
  StereoRenderer r(world, {}, 13);
  WorldState s;
  s.pipes.push_back(pipe_ahead(0.0, 0.1, 1.7, 0.0, 0.0));
  const StereoPair img = r.render(s, 0);
  ASSERT_TRUE(locator.locate(img.left, img.right, 0.0, 0.0).found());

  cv::Mat colour;
  cv::cvtColor(img.left, colour, cv::COLOR_GRAY2BGR);
  EXPECT_TRUE(locator.locate(colour, img.right, 0.0, 0.0).found()) << "colour is converted";

  vision::PipeResult res = locator.locate(cv::Mat(), img.right, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::bad_image);
  EXPECT_NE(res.reason.find("left"), std::string::npos);

  cv::Mat small;
  cv::resize(img.right, small, cv::Size(320, 240));
  res = locator.locate(img.left, small, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::bad_image);
  EXPECT_NE(res.reason.find("right"), std::string::npos);

  cv::Mat white(480, 640, CV_8UC1, cv::Scalar(255));
  img.left(cv::Rect(300, 0, 20, 480)).copyTo(white(cv::Rect(300, 0, 20, 480)));
  res = locator.locate(white, img.right, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::overexposed);

  const cv::Mat black(480, 640, CV_8UC1, cv::Scalar(3));
  res = locator.locate(img.left, black, 0.0, 0.0);
  EXPECT_EQ(res.status, vision::PipeStatus::camera_black);
  EXPECT_NE(res.reason.find("right"), std::string::npos);
}

TEST_F(PipeAccuracy, ThePlaneHeightMovesTheGrabPointAlongTheTiltedAxis) {
  StereoRenderer r(world, {}, 14);
  WorldState s;
  s.pipes.push_back(pipe_ahead(0.0, 0.0, 1.75, 0.04, 0.0));
  const StereoPair img = r.render(s, 0);
  const vision::PipeResult at0 = locator.locate(img.left, img.right, 0.0, 0.0);
  const vision::PipeResult at30 = locator.locate(img.left, img.right, 0.0, 0.3);
  ASSERT_TRUE(at0.found());
  ASSERT_TRUE(at30.found());
  EXPECT_NEAR(at30.grab_point_m.z(), 0.3, 1e-9);
  EXPECT_NEAR(at30.grab_point_m.x() - at0.grab_point_m.x(), 0.3 * std::tan(0.04), 0.004);
  EXPECT_GT(at0.confidence, 0.5);
  EXPECT_NEAR(at0.diameter_m, 0.073, 0.01);
}

}  // namespace
}  // namespace tdh::sim
