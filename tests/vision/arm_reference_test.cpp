// The surveyed arm-error polynomial (thesis 6.2.2): what it recovers from a
// handful of reference poses, what it refuses, and the set-points it gives.
#include "tdh/vision/arm_reference.hpp"

#include "calibration_fixture.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

namespace tdh::vision {
namespace {

constexpr double kDeg = M_PI / 180.0;
const std::vector<double> kHeights{0.085, 0.185, 0.285, 0.385};

// A 3 x 3 grid over the default sweep's sector, without its centre.
std::vector<Joints> ring_poses() {
  std::vector<Joints> q;
  for (double d2 : {0.61, 0.85, 1.09}) {
    for (double t3 : {-108.0, -90.0, -72.0}) {
      if (d2 == 0.85 && t3 == -90.0) continue;
      q.push_back({0.0, d2, t3 * kDeg});
    }
  }
  return q;
}

// The points a survey of `error` would give (pixels unused by the fit).
std::vector<ReferencePoint> survey(const TdhGeometry& g, const std::vector<Joints>& poses,
                                   const std::function<Vec3(const Joints&, double)>& error, double sigma_m,
                                   unsigned seed = 3) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, sigma_m);
  std::vector<ReferencePoint> out;
  for (const auto& q : poses) {
    for (double h : kHeights) {
      ReferencePoint p;
      p.joints = q;
      p.led_height_m = h;
      p.surveyed_p0 = forward(g, q) + Vec3(0, 0, h) + error(q, h) + Vec3(n(rng), n(rng), n(rng));
      out.push_back(p);
    }
  }
  return out;
}

TEST(ArmReference, RecoversADropQuadraticInTheRadialJointFromEightPoses) {
  const TdhGeometry g;
  // 25 mm at full retraction of the sector, falling to 0 at its far end.
  auto drop = [](const Joints& q, double) {
    const double u = (1.15 - q.d2_m) / 0.6;
    return Vec3(0, 0, -0.025 * u * u);
  };
  const auto pts = survey(g, ring_poses(), drop, 0.0005);
  const ReferenceFit fit = fit_arm_polynomial(pts, g);
  ASSERT_TRUE(fit.ok) << fit.reason;
  EXPECT_EQ(fit.poses, 8);
  EXPECT_EQ(fit.poly.order, 2);
  // Anywhere in the sector (not only at the poses) within 1 mm.
  for (double d2 : {0.58, 0.7, 0.95, 1.12}) {
    for (double t3 : {-110.0, -95.0, -70.0}) {
      const Joints q{0.0, d2, t3 * kDeg};
      const double lateral = g.a3_m * std::cos(t3 * kDeg);
      EXPECT_NEAR(fit.poly.error_m(0.0, d2, lateral, 0.2).z(), drop(q, 0.2).z(), 1e-3) << d2 << " " << t3;
    }
  }
  EXPECT_LT(fit.fit_rms_m, 1e-3);
}

TEST(ArmReference, ATwistedArmIsFittedAsTheToolsLean) {
  const TdhGeometry g;
  // Sideways shift proportional to the LED's height, the same at every pose.
  auto lean = [](const Joints&, double h) { return Vec3(0.006 * h, 0.0, 0.0); };
  const ReferenceFit fit = fit_arm_polynomial(survey(g, ring_poses(), lean, 0.0002), g);
  ASSERT_TRUE(fit.ok) << fit.reason;
  EXPECT_NEAR(fit.poly.lean_per_m.x(), 0.006, 1e-3);
  EXPECT_NEAR(fit.poly.error_m(0.0, 0.8, std::cos(-80 * kDeg), 0.0).norm(), 0.0, 5e-4);
}

TEST(ArmReference, ATwistGrowingWithTheta3IsFittedAsALeanVaryingWithTheJoints) {
  const TdhGeometry g;
  // The gripper arm twists with theta3: the tool's bar tilts sideways (across
  // the arm) by 30 mrad per 20 deg from -90 deg, so its top LED moves 12 mm
  // from one edge of the sector to the other.
  auto twist = [](const Joints& q, double h) -> Vec3 {
    const double tilt = 0.03 * (q.theta3_rad + 90.0 * kDeg) / (20.0 * kDeg);
    const double a = q.theta1_rad - q.theta3_rad;  // the arm's direction in {0}
    return Vec3(-std::sin(a), std::cos(a), 0.0) * (h * tilt);
  };
  const ReferenceFit fit = fit_arm_polynomial(survey(g, ring_poses(), twist, 0.0002), g);
  ASSERT_TRUE(fit.ok) << fit.reason;
  EXPECT_TRUE(fit.poly.has_varying_lean());
  // Between the poses, at the top LED: within 2 mm (the lean turns with the
  // arm, which a lean linear in the joints follows to about 1.5 mm; a
  // constant one is off by 7-9 mm at -105 and -80 deg).
  for (double d2 : {0.7, 0.95}) {
    for (double t3 : {-105.0, -80.0}) {
      const Joints q{0.0, d2, t3 * kDeg};
      const double lateral = g.a3_m * std::cos(t3 * kDeg);
      EXPECT_LT((fit.poly.error_m(0.0, d2, lateral, 0.385) - twist(q, 0.385)).norm(), 2e-3) << d2 << " " << t3;
    }
  }
  // The lean is the tool's: the gripper itself (h = 0) is not moved.
  EXPECT_LT(fit.poly.error_m(0.0, 0.8, std::cos(-80 * kDeg), 0.0).norm(), 5e-4);
}

TEST(ArmReference, RefusesTooFewPosesAndPosesOnOneLine) {
  const TdhGeometry g;
  auto none = [](const Joints&, double) { return Vec3(0, 0, 0); };
  auto five = ring_poses();
  five.resize(5);
  const ReferenceFit few = fit_arm_polynomial(survey(g, five, none, 0.0005), g);
  EXPECT_FALSE(few.ok);
  EXPECT_NE(few.reason.find("5 reference poses"), std::string::npos) << few.reason;
  EXPECT_NE(few.reason.find("at least 6"), std::string::npos) << few.reason;
  // Eight poses where d2 and theta3 move together: u and v cannot be told apart.
  std::vector<Joints> line;
  for (int k = 0; k < 8; ++k) line.push_back({0.0, 0.6 + 0.07 * k, (-110.0 + 5.0 * k) * kDeg});
  const ReferenceFit diag = fit_arm_polynomial(survey(g, line, none, 0.0005), g);
  EXPECT_FALSE(diag.ok);
  EXPECT_NE(diag.reason.find("do not constrain"), std::string::npos) << diag.reason;
}

TEST(ArmReference, TheCorrectionTurnsWithTheTorso) {
  ArmPolynomial p;
  p.order = 0;
  p.coeffs = {Vec3(0.0, 0.01, -0.002)};  // 1 cm outwards along the arm, 2 mm down
  const Vec3 e = p.error_m(90 * kDeg, 0.8, 0.0, 0.0);
  // At theta1 = 90 deg the torso's forward axis is -x0 (thesis eq. 4-2).
  EXPECT_NEAR(e.x(), -0.01, 1e-12);
  EXPECT_NEAR(e.y(), 0.0, 1e-12);
  EXPECT_NEAR(e.z(), -0.002, 1e-12);
}

TEST(ArmReference, CompensatedSetPointsPutTheRealGripperOnTheTarget) {
  const TdhGeometry g;
  ArmPolynomial p;
  p.order = 1;
  p.d2_mid_m = 0.85;
  p.d2_half_m = 0.3;
  p.lateral_mid_m = 0.0;
  p.lateral_half_m = 0.38;
  p.coeffs = {Vec3(0.003, -0.008, -0.004), Vec3(0.002, 0.004, 0.003), Vec3(-0.001, 0.002, 0.0)};
  for (const Vec2& target : {Vec2(0.0, 1.8), Vec2(-0.3, 1.6), Vec2(0.35, 1.95)}) {
    const IkResult r = inverse_compensated(g, p, target, -90 * kDeg);
    ASSERT_TRUE(r.ok());
    const Joints& q = r.joints;
    const Vec3 real = forward(g, q) + p.error_m(q.theta1_rad, q.d2_m, g.a3_m * std::cos(q.theta3_rad), 0.0);
    EXPECT_NEAR((real.head<2>() - target).norm(), 0.0, 1e-4) << target.transpose();
    // Uncompensated, the same target is missed by the error itself.
    const IkResult plain = inverse(g, target, -90 * kDeg);
    ASSERT_TRUE(plain.ok());
    const Joints& qp = plain.joints;
    const Vec3 missed = forward(g, qp) + p.error_m(qp.theta1_rad, qp.d2_m, g.a3_m * std::cos(qp.theta3_rad), 0.0);
    EXPECT_GT((missed.head<2>() - target).norm(), 0.003);
  }
}

// The survey check: a reference point is a typo when it disagrees with its
// images by more than their own triangulation explains there (and by more
// than the floor), not by more than one fixed distance for every rig.
TEST(ArmReference, ASurveyIsJudgedByEachPointsOwnTriangulationUncertainty) {
  const auto rig = testing::make_rig();
  StereoModel model = testing::oracle_model(rig);
  auto points = [&](double pixel_sigma_px, unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, pixel_sigma_px);
    std::vector<ReferencePoint> out;
    long line = 2;
    for (double y : {1.55, 1.85, 2.15}) {
      for (double x : {-0.35, 0.0, 0.35}) {
        for (double h : kHeights) {
          ReferencePoint p;
          p.surveyed_p0 = Vec3(x, y, h);
          p.led_height_m = h;
          p.left_px = *project(rig.left, base_to_torso(0.0, p.surveyed_p0)) + Vec2(n(rng), n(rng));
          p.right_px = *project(rig.right, base_to_torso(0.0, p.surveyed_p0)) + Vec2(n(rng), n(rng));
          p.line = line++;
          out.push_back(p);
        }
      }
    }
    return out;
  };

  // A precise rig (0.2 px): an exact survey passes (its far points
  // disagree by several millimetres in depth all the same); 25 mm across the
  // line of sight on one point is a typo.
  model.figures.rms_reproj_px = 0.2 * std::sqrt(2.0);
  auto pts = points(0.2, 5);
  ReferenceAccuracy a = reference_accuracy(model, pts);
  EXPECT_EQ(a.n, 36);
  EXPECT_FALSE(a.refused) << "line " << a.refused_line << ": " << a.refused_error_m * 1e3 << " mm";
  pts[17].surveyed_p0.x() += 0.025;
  a = reference_accuracy(model, pts);
  EXPECT_TRUE(a.refused);
  EXPECT_EQ(a.refused_line, 19);
  EXPECT_NEAR(a.refused_error_m, 0.025, 0.003);
  EXPECT_DOUBLE_EQ(a.refused_allowance_m, 0.010);  // the floor: the images explain far less across the view

  // A coarse rig (1.5 px, as blurred LEDs or a longer range give): its
  // points disagree with a perfect survey by far more than 10 mm, and are
  // not typos; 8 cm across the view on a near one is.
  model.figures.rms_reproj_px = 1.5 * std::sqrt(2.0);
  pts = points(1.5, 6);
  a = reference_accuracy(model, pts);
  EXPECT_GT(a.max_m, 0.010) << "the test needs points the fixed 10 mm would refuse";
  EXPECT_FALSE(a.refused) << "line " << a.refused_line << ": " << a.refused_error_m * 1e3 << " mm against "
                          << a.refused_allowance_m * 1e3 << " mm";
  pts[1].surveyed_p0.x() += 0.08;
  a = reference_accuracy(model, pts);
  EXPECT_TRUE(a.refused);
  EXPECT_EQ(a.refused_line, 3);
  EXPECT_GT(a.refused_allowance_m, 0.010);
  EXPECT_EQ(a.refused_sigmas, 5.0);  // noise alone: the points' median is well under one sigma
  EXPECT_LT(a.median_sigmas, 1.0);
  EXPECT_NEAR(a.refused_allowance_m, 5.0 * a.refused_sigma_m, 1e-12);

  // A model a little off everywhere (its baseline 5 mm short, 1 %, as a
  // slightly wrong solve would be): every point disagrees more, up to 2 cm,
  // the bound grows with their median, and only the typo stands out.
  model.figures.rms_reproj_px = 0.2 * std::sqrt(2.0);
  pts = points(0.2, 7);
  model.right.t.x() *= 0.99;
  a = reference_accuracy(model, pts);
  EXPECT_GT(a.median_sigmas, 1.0);
  EXPECT_GT(a.max_m, 0.015);
  EXPECT_FALSE(a.refused) << "line " << a.refused_line << ": " << a.refused_error_m * 1e3 << " mm against "
                          << a.refused_allowance_m * 1e3 << " mm";
  pts[5].surveyed_p0.x() -= 0.08;
  a = reference_accuracy(model, pts);
  EXPECT_TRUE(a.refused);
  EXPECT_EQ(a.refused_line, 7);
}

}  // namespace
}  // namespace tdh::vision
