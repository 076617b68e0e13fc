#include "tdh/sim/plc/motion.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace tdh::sim::plc {
namespace {

constexpr double kDt = 0.010;

// A step of 1 m on an axis limited to 0.5 m/s and 1 m/s^2: the velocity never
// exceeds 0.5, it never changes by more than a_max dt per scan, the target is
// reached without overshoot, in about the trapezoid's time (1 / 0.5 + 0.5 / 1 = 2.5 s).
TEST(Axis, StepResponseRespectsVelocityAndAccelerationLimits) {
  Axis a({0.0, 2.0, 0.5, 1.0}, 0.2);
  double v_prev = 0.0, max_v = 0.0, max_dv = 0.0, max_p = 0.0;
  int steps = 0;
  while (steps < 1000 && !(a.state().position == 1.2 && a.state().velocity == 0.0)) {
    a.track(1.2, kDt);
    max_v = std::max(max_v, std::abs(a.state().velocity));
    max_dv = std::max(max_dv, std::abs(a.state().velocity - v_prev));
    max_p = std::max(max_p, a.state().position);
    v_prev = a.state().velocity;
    ++steps;
  }
  EXPECT_LE(max_v, 0.5 + 1e-12);
  EXPECT_NEAR(max_v, 0.5, 1e-9);  // it does cruise at the limit
  EXPECT_LE(max_dv, 1.0 * kDt + 1e-12);
  EXPECT_LE(max_p, 1.2 + 1e-12);  // no overshoot
  EXPECT_DOUBLE_EQ(a.state().position, 1.2);
  EXPECT_NEAR(steps * kDt, 2.5, 0.1);
}

// A target moving at 0.2 m/s (a swaying pipe's speed): chased as a fixed
// point the axis trails it by about v^2 / 2a (20 mm at 1 m/s^2); told the
// target's velocity it closes the gap and follows within one scan's travel
// (2 mm), still within its acceleration limit.
TEST(Axis, VelocityFeedForwardFollowsAMovingTargetWithoutLag) {
  for (bool ff : {false, true}) {
    Axis a({0.0, 2.0, 0.5, 1.0}, 0.5);
    double target = 0.5, v_prev = 0.0, max_dv = 0.0, lag = 0.0;
    for (int k = 0; k < 300; ++k) {
      target += 0.2 * kDt;
      a.track(target, kDt, 1.0, ff ? 0.2 : 0.0);
      max_dv = std::max(max_dv, std::abs(a.state().velocity - v_prev));
      v_prev = a.state().velocity;
      lag = target - a.state().position;
    }
    EXPECT_LE(max_dv, 1.0 * kDt + 1e-12) << ff;
    if (ff) {
      EXPECT_LE(std::abs(lag), 0.2 * kDt + 1e-9);
      EXPECT_NEAR(a.state().velocity, 0.2, 1e-6);
    } else {
      EXPECT_NEAR(lag, 0.2 * 0.2 / 2.0, 0.006);
    }
  }
}

TEST(Axis, ShortStepNeverReachesCruiseSpeed) {
  // 0.1 m at 1 m/s^2: a triangle profile with a peak of sqrt(a d) = 0.316 m/s.
  Axis a({0.0, 2.0, 0.5, 1.0}, 0.0);
  double max_v = 0.0;
  for (int i = 0; i < 200; ++i) {
    a.track(0.1, kDt);
    max_v = std::max(max_v, a.state().velocity);
  }
  EXPECT_NEAR(a.state().position, 0.1, 1e-12);
  EXPECT_LT(max_v, 0.33);
  EXPECT_GT(max_v, 0.27);
}

TEST(Axis, TargetOutsideTheLimitsStopsAtTheLimit) {
  Axis a({-1.0, 1.0, 1.0, 2.0}, 0.9);
  for (int i = 0; i < 300; ++i) a.track(5.0, kDt);
  EXPECT_DOUBLE_EQ(a.state().position, 1.0);
  EXPECT_DOUBLE_EQ(a.state().velocity, 0.0);
}

TEST(Axis, ControlledStopDeceleratesAtMaxAcceleration) {
  Axis a({-10.0, 10.0, 1.0, 2.0}, 0.0);
  for (int i = 0; i < 200; ++i) a.track(9.0, kDt);  // cruising at 1 m/s
  ASSERT_NEAR(a.state().velocity, 1.0, 1e-9);
  int scans = 0;
  double v_prev = a.state().velocity;
  while (a.state().velocity > 0.0 && scans < 1000) {
    a.stop(kDt);
    EXPECT_NEAR(v_prev - a.state().velocity, std::min(v_prev, 2.0 * kDt), 1e-12);
    v_prev = a.state().velocity;
    ++scans;
  }
  EXPECT_EQ(scans, 50);  // 1 m/s at 2 m/s^2 = 0.5 s
}

TEST(MotionController, EveryJointWithinItsOwnLimits) {
  RobotSpec r;
  MotionController mc(r, {0.0, 0.5, -1.5});
  Joints prev_v{0, 0, 0};
  for (int i = 0; i < 600; ++i) {
    mc.track({1.0, 1.3, -0.5}, kDt);
    const Joints v = mc.velocity();
    EXPECT_LE(std::abs(v.theta1_rad), r.max_velocity[0] + 1e-12);
    EXPECT_LE(std::abs(v.d2_m), r.max_velocity[1] + 1e-12);
    EXPECT_LE(std::abs(v.theta3_rad), r.max_velocity[2] + 1e-12);
    EXPECT_LE(std::abs(v.theta1_rad - prev_v.theta1_rad), r.max_acceleration[0] * kDt + 1e-12);
    EXPECT_LE(std::abs(v.d2_m - prev_v.d2_m), r.max_acceleration[1] * kDt + 1e-12);
    EXPECT_LE(std::abs(v.theta3_rad - prev_v.theta3_rad), r.max_acceleration[2] * kDt + 1e-12);
    prev_v = v;
  }
  EXPECT_TRUE(mc.reached({1.0, 1.3, -0.5}));
}

}  // namespace
}  // namespace tdh::sim::plc
