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
  EXPECT_NEAR(true_gripper_point(w.robot, retracted).z(), -w.robot.sag.max_drop_m, 1e-12);
  EXPECT_NEAR(true_gripper_point(w.robot, extended).z(), 0.0, 1e-12);
  EXPECT_NEAR(nominal_led_points(w.robot, w.tool, retracted)[0].z(), 0.085, 1e-12);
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
