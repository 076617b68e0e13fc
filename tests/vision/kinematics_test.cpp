#include "tdh/vision/kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace tdh::vision {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(Frames, T01MatchesThesisEq4_2) {
  const double th = 0.3;
  Mat4 t = T01(th);
  EXPECT_DOUBLE_EQ(t(0, 0), std::cos(th));
  EXPECT_DOUBLE_EQ(t(0, 2), -std::sin(th));
  EXPECT_DOUBLE_EQ(t(1, 0), std::sin(th));
  EXPECT_DOUBLE_EQ(t(1, 2), std::cos(th));
  EXPECT_DOUBLE_EQ(t(2, 1), -1.0);
  EXPECT_DOUBLE_EQ(t(3, 3), 1.0);
  // Torso axes at theta1 = 0: z1 points forward (y0), y1 points down (-z0).
  EXPECT_TRUE(torso_to_base(0.0, Vec3(0, 0, 1)).isApprox(Vec3(0, 1, 0)));
  EXPECT_TRUE(torso_to_base(0.0, Vec3(0, 1, 0)).isApprox(Vec3(0, 0, -1)));
  const Vec3 p(0.2, -1.1, 1.7);
  EXPECT_TRUE(base_to_torso(th, torso_to_base(th, p)).isApprox(p, 1e-12));
}

TEST(Kinematics, ClosedFormForwardEqualsDhChain) {
  TdhGeometry g;
  g.a3_m = 1.05;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> a(-M_PI, M_PI), d(0.2, 1.5);
  for (int i = 0; i < 100; ++i) {
    Joints q{a(rng), d(rng), a(rng)};
    Vec3 fk = forward(g, q);
    Vec3 dh = forward_transform(g, q).col(3).head<3>();
    EXPECT_NEAR((fk - dh).norm(), 0.0, 1e-12);
    EXPECT_NEAR(fk.z(), 0.0, 1e-12);
  }
}

TEST(Kinematics, ArmStraightAheadAtZeroTorso) {
  TdhGeometry g;
  g.a3_m = 1.0;
  Vec3 p = forward(g, {0.0, 0.75, -90 * kDeg});
  EXPECT_NEAR(p.x(), 0.0, 1e-12);
  EXPECT_NEAR(p.y(), 1.75, 1e-12);
}

TEST(Kinematics, ForwardOfInverseIsTheTarget) {
  TdhGeometry g;
  g.a3_m = 1.0;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(-0.45, 0.45), y(1.5, 2.0), t3(-110 * kDeg, -70 * kDeg);
  for (int i = 0; i < 200; ++i) {
    Vec2 target(x(rng), y(rng));
    double th3 = t3(rng);
    IkResult r = inverse(g, target, th3);
    ASSERT_TRUE(r.ok()) << to_string(r.status);
    EXPECT_DOUBLE_EQ(r.joints.theta3_rad, th3);
    Vec3 p = forward(g, r.joints);
    EXPECT_NEAR(p.x(), target.x(), 1e-10);
    EXPECT_NEAR(p.y(), target.y(), 1e-10);
  }
}

TEST(Kinematics, UnreachableAndLimitsGiveStatusNotJoints) {
  TdhGeometry g;
  g.a3_m = 1.0;
  // theta3 = 0: the arm points sideways, so targets closer than a3 to the axis are unreachable.
  EXPECT_EQ(inverse(g, {0.1, 0.2}, 0.0).status, IkStatus::unreachable);
  EXPECT_EQ(inverse(g, {0.0, 5.0}, -M_PI / 2).status, IkStatus::d2_limit);
  EXPECT_EQ(inverse(g, {0.0, -1.8}, -M_PI / 2).status, IkStatus::theta1_limit);
  EXPECT_EQ(inverse(g, {0.0, 1.8}, 0.5).status, IkStatus::theta3_limit);
  EXPECT_EQ(inverse(g, {std::nan(""), 1.8}, -M_PI / 2).status, IkStatus::invalid_input);
}

}  // namespace
}  // namespace tdh::vision
