// The service's surveyed reference step (CALIB_REFERENCE) without processes:
// the survey file's rows grouped into poses, a pose recorded from the
// median of its frames, the refusals of a PLC at another pose than it says.
#include "tdh/service/reference_step.hpp"

#include <gtest/gtest.h>

namespace tdh::service {
namespace {

using vision::Joints;
using vision::Vec2;
using vision::Vec3;

const std::vector<double> kHeights{0.085, 0.185, 0.285, 0.385};

// Two poses of four LEDs, as tdh-calib synth writes them (lines 2-9).
std::vector<vision::ReferencePoint> survey() {
  std::vector<vision::ReferencePoint> out;
  long line = 2;
  for (const Joints& q : {Joints{0.0, 0.9, -1.6}, Joints{0.0, 1.2, -1.4}}) {
    for (double h : kHeights) {
      vision::ReferencePoint p;
      p.surveyed_p0 = Vec3(0.1, q.d2_m + 0.9, h);
      p.joints = q;
      p.led_height_m = h;
      p.line = line++;
      out.push_back(p);
    }
  }
  return out;
}

vision::TdhGeometry geometry() {
  vision::TdhGeometry g;
  g.a3_m = 1.0;
  return g;
}

ReferenceConfig config() {
  ReferenceConfig c;
  c.frames_per_pose = 3;
  c.pose_tolerance_m = 0.005;
  return c;
}

// The LEDs of a frame, in scrambled order: image y grows downwards, so the
// highest LED is the smallest y.
void leds(double dx, std::vector<Vec2>& l, std::vector<Vec2>& r) {
  l = {Vec2(300 + dx, 250), Vec2(300 + dx, 100), Vec2(300 + dx, 300), Vec2(300 + dx, 180)};
  r = {Vec2(200 + dx, 252), Vec2(200 + dx, 102), Vec2(200 + dx, 302), Vec2(200 + dx, 182)};
}

TEST(ReferenceStep, GroupsTheSurveyIntoPosesInTheFilesOrder) {
  const auto poses = group_survey(survey());
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[0].leds.size(), 4u);
  EXPECT_EQ(poses[0].line, 2);
  EXPECT_EQ(poses[1].line, 6);
  EXPECT_DOUBLE_EQ(poses[1].joints.d2_m, 1.2);
}

TEST(ReferenceStep, RecordsEachPoseFromTheMedianOfItsFramesAndPairsItsLedsWithTheSurvey) {
  ReferenceStep s(group_survey(survey()), config(), kHeights, geometry());
  s.start(0);
  EXPECT_EQ(s.wanted(), 2);
  std::vector<Vec2> l, r;
  leds(0.0, l, r);
  // Moving (pose 0): nothing counted.
  EXPECT_EQ(s.add(0, {0.0, 0.9, -1.6}, l, r), ReferenceStep::Verdict::ignored);
  // At pose 1: three frames, one of them 40 px off (a wrong detection): the median ignores it.
  EXPECT_EQ(s.add(1, {0.0, 0.9001, -1.6}, l, r), ReferenceStep::Verdict::counted);
  leds(40.0, l, r);
  EXPECT_EQ(s.add(1, {0.0, 0.9002, -1.6}, l, r), ReferenceStep::Verdict::counted);
  leds(0.5, l, r);
  EXPECT_EQ(s.add(1, {0.0, 0.9, -1.6}, l, r), ReferenceStep::Verdict::recorded);
  EXPECT_EQ(s.last_recorded(), 1);
  EXPECT_FALSE(s.complete());
  EXPECT_EQ(s.add(1, {0.0, 0.9, -1.6}, l, r), ReferenceStep::Verdict::ignored);  // already recorded
  for (int i = 0; i < 3; ++i) s.add(2, {0.0, 1.2, -1.4}, l, r);
  EXPECT_TRUE(s.complete());
  const auto pts = s.points();
  ASSERT_EQ(pts.size(), 8u);
  // Pose 1's highest LED (0.385 m) is the top of the image (y 100); x the median 300.5.
  const auto& top = pts[3];
  EXPECT_DOUBLE_EQ(top.led_height_m, 0.385);
  EXPECT_DOUBLE_EQ(top.left_px.x(), 300.5);
  EXPECT_DOUBLE_EQ(top.left_px.y(), 100.0);
  EXPECT_DOUBLE_EQ(top.right_px.y(), 102.0);
  EXPECT_DOUBLE_EQ(pts[0].left_px.y(), 300.0);  // the lowest LED, the bottom of the image
  EXPECT_DOUBLE_EQ(top.joints.d2_m, 0.9001);    // the encoders' median
  EXPECT_EQ(top.line, 5);
  // The robot stands 0.1 mm further out than taught: the survey moves with
  // forward kinematics by as much.
  const vision::Vec3 moved = vision::forward(geometry(), {0.0, 0.9001, -1.6}) - vision::forward(geometry(), {0.0, 0.9, -1.6});
  EXPECT_NEAR(moved.norm(), 0.0001, 1e-9);
  EXPECT_NEAR((top.surveyed_p0 - (Vec3(0.1, 1.8, 0.385) + moved)).norm(), 0.0, 1e-12);
}

TEST(ReferenceStep, RefusesAPoseWhoseEncodersAreNotTheSurveys) {
  ReferenceStep s(group_survey(survey()), config(), kHeights, geometry());
  s.start(0);
  std::vector<Vec2> l, r;
  leds(0.0, l, r);
  // The PLC says pose 2 but holds the tool at pose 1.
  EXPECT_EQ(s.add(2, {0.0, 0.9, -1.6}, l, r), ReferenceStep::Verdict::refused);
  EXPECT_NE(s.why().find("pose 2 (line 6)"), std::string::npos) << s.why();
  // A pose beyond those the step visits.
  s.start(1);
  EXPECT_EQ(s.add(2, {0.0, 1.2, -1.4}, l, r), ReferenceStep::Verdict::refused);
  EXPECT_NE(s.why().find("poses 1 to 1"), std::string::npos) << s.why();
}

}  // namespace
}  // namespace tdh::service
