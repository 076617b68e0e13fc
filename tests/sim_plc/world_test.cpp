#include "tdh/config/config_error.hpp"
#include "tdh/sim/world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace tdh::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;
const std::string kDefault = std::string(TDH_SOURCE_DIR) + "/config/scenarios/default.yaml";

// DESIGN.md section 5: the default world reproduces the thesis' rig.
TEST(DefaultWorld, LedSweepIsSeenByBothCamerasWithThesisDisparity) {
  World w = load_world(kDefault);
  double dmin = 1e9, dmax = 0, dy = 0;
  for (double d2 : {w.sweep.d2_m[0], w.sweep.d2_m[1]}) {
    for (double t3 : {w.sweep.theta3_rad[0], w.sweep.theta3_rad[1]}) {
      for (const Vec3& p0 : true_led_points(w.robot, w.tool, {w.sweep.theta1_rad, d2, t3})) {
        const Vec3 p1 = vision::base_to_torso(w.sweep.theta1_rad, p0);
        auto l = vision::project(w.rig.left, p1);
        auto r = vision::project(w.rig.right, p1);
        ASSERT_TRUE(l && r);
        EXPECT_TRUE(w.rig.image.contains(*l, 5.0)) << l->transpose();
        EXPECT_TRUE(w.rig.image.contains(*r, 5.0)) << r->transpose();
        dmin = std::min(dmin, l->x() - r->x());
        dmax = std::max(dmax, l->x() - r->x());
        dy = std::max(dy, std::abs(l->y() - r->y()));
      }
    }
  }
  EXPECT_GT(dmin, 150.0);
  EXPECT_LT(dmax, 235.0);
  EXPECT_GT(dy, 0.3);  // the small misalignment is there...
  EXPECT_LT(dy, 6.0);  // ...and small
}

TEST(DefaultWorld, ValidationAreasAreVisibleOverTheTorsoRange) {
  World w = load_world(kDefault);
  for (const auto& area : w.validation.areas) {
    for (double x : area.x_m) {
      for (double y : area.y_m) {
        // The torso turns towards the point being measured within its range.
        const Vec3 p0(x, y, w.validation.led_height_m);
        const double th = std::clamp(std::atan2(-x, y), w.validation.theta1_rad[0], w.validation.theta1_rad[1]);
        const Vec3 p1 = vision::base_to_torso(th, p0);
        EXPECT_TRUE(vision::project(w.rig.left, p1).has_value());
        EXPECT_TRUE(vision::project(w.rig.right, p1).has_value());
      }
    }
  }
}

TEST(DefaultWorld, ArmSagLowersTheRetractedGripper) {
  World w = load_world(kDefault);
  const auto& lim = w.robot.geometry.limits;
  Joints retracted{0.0, lim.d2_min_m, -90 * kDeg}, extended{0.0, lim.d2_max_m, -90 * kDeg};
  EXPECT_NEAR(true_gripper_point(w.robot, retracted).z(), -w.robot.arm_error.size_m, 1e-12);
  EXPECT_NEAR(true_gripper_point(w.robot, extended).z(), 0.0, 1e-12);
  EXPECT_NEAR(nominal_led_points(w.robot, w.tool, retracted)[0].z(), 0.085, 1e-12);
}

// Every arm-error shape of the scenario keys, at the joints where its size
// is defined (world.hpp), and zero where it is zero.
TEST(ArmError, EachShapeHasItsSizeWhereItIsLargest) {
  World w = default_world();
  const auto& lim = w.robot.geometry.limits;
  const double span = lim.d2_max_m - lim.d2_min_m;
  auto at = [&](ArmErrorShape shape, double size, const Joints& q, double h = 0.0, double dir = 1.0) {
    RobotSpec r = w.robot;
    r.arm_error = {shape, size};
    return Vec3(true_tool_point(r, q, h, dir) - vision::forward(r.geometry, q) - Vec3(0, 0, h));
  };
  const Joints retracted{0.0, lim.d2_min_m, -90 * kDeg}, mid{0.0, lim.d2_min_m + 0.5 * span, -90 * kDeg},
      extended{0.0, lim.d2_max_m, -90 * kDeg};
  EXPECT_NEAR(at(ArmErrorShape::sag_retraction, 0.01, mid).z(), -0.005, 1e-12);
  EXPECT_NEAR(at(ArmErrorShape::quadratic_d2, 0.02, retracted).z(), -0.02, 1e-12);
  EXPECT_NEAR(at(ArmErrorShape::quadratic_d2, 0.02, mid).z(), -0.005, 1e-12);
  EXPECT_NEAR(at(ArmErrorShape::quadratic_d2, 0.02, extended).z(), 0.0, 1e-12);
  // Reach: zero straight ahead at full retraction, size_m a d2 span further out.
  EXPECT_NEAR(at(ArmErrorShape::reach, 0.01, retracted).z(), 0.0, 1e-12);
  EXPECT_NEAR(at(ArmErrorShape::reach, 0.01, extended).z(), -0.01, 1e-12);
  // Twist: the gripper point stays, a point 1 m up the bar moves sideways
  // (x0 at theta1 = 0, theta3 = -45 deg) by sin(size_m / 1 m).
  const Joints turned{0.0, 0.8, -45 * kDeg};
  EXPECT_NEAR(at(ArmErrorShape::twist_theta3, 0.01, turned).norm(), 0.0, 1e-12);
  const Vec3 lean = at(ArmErrorShape::twist_theta3, 0.01, turned, 1.0);
  EXPECT_NEAR(std::hypot(lean.x(), lean.y()), std::sin(0.01), 1e-12);
  EXPECT_NEAR(at(ArmErrorShape::twist_theta3, 0.01, mid, 1.0).norm(), 0.0, 1e-12);
  // Backlash: half the play behind the last motion, along the radial joint (y0 at theta1 = 0).
  EXPECT_NEAR(at(ArmErrorShape::backlash_d2, 0.004, mid, 0.0, 1.0).y(), -0.002, 1e-12);
  EXPECT_NEAR(at(ArmErrorShape::backlash_d2, 0.004, mid, 0.0, -1.0).y(), 0.002, 1e-12);
}

TEST(ArmError, ScenarioKeysChooseTheShapeAndRefuseUnknownOnes) {
  auto path = std::filesystem::temp_directory_path() / "tdh_arm_error_scenario.yaml";
  {
    std::ofstream f(path);
    f << "world:\n  robot:\n    arm_error: {shape: twist_theta3, size_m: 0.004}\n";
  }
  const World w = load_world(path.string());
  EXPECT_EQ(w.robot.arm_error.shape, ArmErrorShape::twist_theta3);
  EXPECT_EQ(w.robot.arm_error.size_m, 0.004);
  {
    std::ofstream f(path);
    f << "world:\n  robot:\n    arm_error: {shape: wobble, size_m: 0.004}\n";
  }
  try {
    load_world(path.string());
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.where(), "world.robot.arm_error.shape");
  }
  {
    std::ofstream f(path);
    f << "world:\n  robot:\n    sag_max_drop_m: 0.01\n    arm_error: {shape: reach, size_m: 0.004}\n";
  }
  EXPECT_THROW(load_world(path.string()), config::ConfigError);
  std::filesystem::remove(path);
}

TEST(GripperMarker, ScenarioKeySwitchesAndPlacesItAndTheTrueMarkerSagsWithTheArm) {
  const World d = load_world(kDefault);
  EXPECT_TRUE(d.marker.enabled);
  EXPECT_EQ(d.marker.offset.side_m, 0.12);
  // The true marker is the nominal one lowered by the arm's sag at the gripper.
  const Joints q{0.1, 0.6, -1.4};
  const Vec3 t = true_marker_point(d.robot, d.marker, q, true_gripper_point(d.robot, q));
  const Vec3 n = vision::nominal_marker_point(d.robot.geometry, q, d.marker.offset);
  EXPECT_NEAR((t - n).x(), 0.0, 1e-12);
  EXPECT_NEAR((t - n).z(), true_gripper_point(d.robot, q).z() - vision::forward(d.robot.geometry, q).z(), 1e-12);
  EXPECT_LT((t - n).z(), -0.005);
  auto path = std::filesystem::temp_directory_path() / "tdh_gripper_marker_scenario.yaml";
  {
    std::ofstream f(path);
    f << "world:\n  gripper_marker: {enabled: false, offset_m: [0.05, -0.1, 0.2]}\n";
  }
  const World w = load_world(path.string());
  EXPECT_FALSE(w.marker.enabled);
  EXPECT_EQ(w.marker.offset.along_m, 0.05);
  EXPECT_EQ(w.marker.offset.up_m, 0.2);
  {
    std::ofstream f(path);
    f << "world:\n  gripper_marker: {lit: false}\n";
  }
  try {
    load_world(path.string());
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.where(), "world.gripper_marker.lit");
  }
  std::filesystem::remove(path);
}

// The reference poses cover the sector in both joints, inset from its edges,
// and are visited round its centre (so the radial joint comes both ways).
TEST(ReferencePoses, EightPosesRingTheSector) {
  World w = default_world();
  const auto poses = reference_poses(w.sweep);
  ASSERT_EQ(poses.size(), 8u);
  int rising = 0, falling = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    EXPECT_GT(poses[i].d2_m, w.sweep.d2_m[0]);
    EXPECT_LT(poses[i].d2_m, w.sweep.d2_m[1]);
    EXPECT_GT(poses[i].theta3_rad, w.sweep.theta3_rad[0]);
    EXPECT_LT(poses[i].theta3_rad, w.sweep.theta3_rad[1]);
    if (i > 0) (poses[i].d2_m > poses[i - 1].d2_m + 1e-9 ? rising : falling) += 1;
  }
  EXPECT_GT(rising, 0);
  EXPECT_GT(falling, 0);
}

TEST(Scenario, BadValuesNameTheKey) {
  auto path = std::filesystem::temp_directory_path() / "tdh_bad_scenario.yaml";
  {
    std::ofstream f(path);
    f << "world:\n  rig:\n    baseline_m: -1\n";
  }
  try {
    load_world(path.string());
    FAIL();
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.where(), "world.rig.baseline_m");
  }
  {
    std::ofstream f(path);
    f << "world:\n  tool:\n    led_heights_m: [0.3, 0.1]\n";
  }
  EXPECT_THROW(load_world(path.string()), config::ConfigError);
  {
    std::ofstream f(path);
    f << "world:\n  robto: {}\n";
  }
  EXPECT_THROW(load_world(path.string()), config::ConfigError);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace tdh::sim
