#include "tdh/vision/triangulation.hpp"

#include "calibration_fixture.hpp"

#include <gtest/gtest.h>

namespace tdh::vision {
namespace {

using testing::make_rig;
using testing::RigOptions;
using testing::sweep;
using testing::SweepOptions;

StereoModel dlt_of(const StereoRig& rig) {
  StereoModel m;
  m.method = ModelMethod::dlt;
  m.H_left = rig.left.projection_matrix() / rig.left.projection_matrix()(2, 3);
  m.H_right = rig.right.projection_matrix() / rig.right.projection_matrix()(2, 3);
  return m;
}

double worst_error(const StereoModel& m, std::span<const CalibrationSample> samples) {
  double worst = 0.0;
  for (const auto& s : samples) {
    const Triangulation t = triangulate(m, s.left_px, s.right_px);
    EXPECT_TRUE(t.ok()) << to_string(t.status);
    worst = std::max(worst, (t.p1 - torso_point(s)).norm());
  }
  return worst;
}

TEST(Triangulation, DltRecoversPointsExactly) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 200;
  EXPECT_LT(worst_error(dlt_of(rig), sweep(rig, o)), 1e-6);
}

TEST(Triangulation, DltWithCorrectionRecoversPointsOfADistortedRigExactly) {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.02;
  ro.k2_right = -0.01;
  const auto rig = make_rig(ro);
  StereoModel m = dlt_of(rig);
  m.correction_left = testing::correction_of(rig.left);
  m.correction_right = testing::correction_of(rig.right);
  SweepOptions o;
  o.positions = 200;
  EXPECT_LT(worst_error(m, sweep(rig, o)), 1e-6);
}

TEST(Triangulation, SdltRecoversPointsExactlyOnAParallelRig) {
  RigOptions ro;
  ro.misaligned = false;
  const auto rig = make_rig(ro);
  const auto cal = calibrate_sdlt(sweep(rig, {}), rig.image);
  ASSERT_TRUE(cal.ok());
  SweepOptions o;
  o.positions = 200;
  o.seed = 99;
  EXPECT_LT(worst_error(cal.model, sweep(rig, o)), 1e-6);
}

TEST(Triangulation, RefinedRecoversPointsOfADistortedRigExactly) {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.02;
  ro.k2_left = 0.005;
  const auto rig = make_rig(ro);
  SweepOptions o;
  o.positions = 200;
  EXPECT_LT(worst_error(testing::oracle_model(rig), sweep(rig, o)), 1e-6);
}

TEST(Triangulation, GaussNewtonImprovesTheLinearPointUnderNoise) {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.02;
  const auto rig = make_rig(ro);
  SweepOptions o;
  o.positions = 300;
  o.pixel_sigma_px = 1.0;
  double sum_linear = 0.0, sum_gn = 0.0;
  const auto samples = sweep(rig, o);
  for (const auto& s : samples) {
    // Reprojection error in observed pixels, which the GN steps minimise.
    auto reproj = [&](const Vec3& X) {
      return (*project(rig.left, X) - s.left_px).squaredNorm() + (*project(rig.right, X) - s.right_px).squaredNorm();
    };
    sum_linear += reproj(triangulate_refined(rig.left, rig.right, s.left_px, s.right_px, 0).p1);
    sum_gn += reproj(triangulate_refined(rig.left, rig.right, s.left_px, s.right_px, 3).p1);
  }
  EXPECT_LT(sum_gn, sum_linear);
}

TEST(Triangulation, PointsBehindACameraAreErrors) {
  const auto rig = make_rig();
  const StereoModel dlt = dlt_of(rig);
  const StereoModel oracle = testing::oracle_model(rig);
  RigOptions ro;
  ro.misaligned = false;
  const auto prig = make_rig(ro);
  const auto sdlt = calibrate_sdlt(sweep(prig, {}), prig.image);
  ASSERT_TRUE(sdlt.ok());
  // A point behind both cameras (above and behind them in {1}) projects to
  // pixels that a linear model would happily triangulate to the mirror point.
  const Vec3 behind = rig.left.centre_torso() - 2.0 * rig.left.R.row(2).transpose() + Vec3(0.265, 0.0, 0.0);
  for (const StereoModel* m : {&dlt, &oracle}) {
    const auto [Pl, Pr] = projection_matrices(*m);
    const Vec2 l = (Pl * behind.homogeneous()).hnormalized();
    const Vec2 r = (Pr * behind.homogeneous()).hnormalized();
    EXPECT_EQ(triangulate(*m, l, r).status, TriangulationStatus::behind_camera) << to_string(m->method);
    EXPECT_FALSE(project_model(*m, behind).has_value());
  }
  const auto [Pl, Pr] = projection_matrices(sdlt.model);
  const Vec2 l = (Pl * behind.homogeneous()).hnormalized(), r = (Pr * behind.homogeneous()).hnormalized();
  EXPECT_EQ(triangulate(sdlt.model, l, r).status, TriangulationStatus::behind_camera);
}

TEST(Triangulation, NanPixelsAreInvalidInput) {
  const auto rig = make_rig();
  const Vec2 nan(std::nan(""), 1.0);
  EXPECT_EQ(triangulate(dlt_of(rig), nan, Vec2(1, 1)).status, TriangulationStatus::invalid_input);
  EXPECT_EQ(triangulate(testing::oracle_model(rig), Vec2(1, 1), nan).status, TriangulationStatus::invalid_input);
  EXPECT_EQ(triangulate_sdlt(Mat54::Identity(), nan, nan).status, TriangulationStatus::invalid_input);
}

// The pipe locator's stereo points: a pixel of one image against a line of
// the other through the true pixel, at slopes a band line has.
TEST(LineTriangulator, APixelAgainstALineThroughItsMatchIsTheLinearTriangulation) {
  const auto rig = make_rig();
  const auto [Pl, Pr] = projection_matrices(dlt_of(rig));
  const LineTriangulator lt(Pl, Pr);
  ASSERT_TRUE(lt.ok());
  SweepOptions o;
  o.positions = 100;
  const auto samples = sweep(rig, o);
  std::size_t n = 0;
  for (const auto& s : samples) {
    for (double slope : {-0.4, 0.0, 0.15}) {
      const Triangulation lin = triangulate_linear(Pl, Pr, s.left_px, s.right_px);
      ASSERT_TRUE(lin.ok());
      Vec3 p;
      // The left pixel against the right image's line, and the other way round.
      ASSERT_TRUE(lt.meet(CameraSide::left, s.left_px,
                          lt.plane_of_line(CameraSide::right, s.right_px.x() - slope * s.right_px.y(), slope), p));
      EXPECT_LT((p - lin.p1).norm(), 1e-9);
      EXPECT_LT((p - torso_point(s)).norm(), 1e-6);
      ASSERT_TRUE(lt.meet(CameraSide::right, s.right_px,
                          lt.plane_of_line(CameraSide::left, s.left_px.x() - slope * s.left_px.y(), slope), p));
      EXPECT_LT((p - lin.p1).norm(), 1e-9);
      ++n;
    }
  }
  EXPECT_EQ(n, 3 * samples.size());
  EXPECT_GT(samples.size(), 99u);
}

TEST(LineTriangulator, RefusesARayAlongThePlaneAPointBehindACameraAndAnAffineCamera) {
  const auto rig = make_rig();
  const auto [Pl, Pr] = projection_matrices(dlt_of(rig));
  const LineTriangulator lt(Pl, Pr);
  Vec3 p;
  // The left image's own line through the pixel: its plane holds the ray.
  const Vec2 u(300.0, 200.0);
  EXPECT_FALSE(lt.meet(CameraSide::left, u, lt.plane_of_line(CameraSide::left, u.x() - 0.1 * u.y(), 0.1), p));
  // A plane across the view 1 m behind the left camera: the ray meets it
  // backwards, where triangulate_linear says behind_camera.
  const Vec3 c = rig.left.centre_torso();
  const Vec3 ahead = rig.left.R.row(2).transpose();
  const Vec3 behind = c - ahead;
  const Eigen::Vector4d plane(ahead.x(), ahead.y(), ahead.z(), -ahead.dot(behind));
  EXPECT_FALSE(lt.meet(CameraSide::left, u, plane, p));
  EXPECT_FALSE(lt.meet(CameraSide::left, Vec2(std::nan(""), 1.0), lt.plane_of_line(CameraSide::right, 300.0, 0.0), p));
  // An affine camera (third row 0 0 0 1) has no centre for a ray.
  Mat34 affine = Pl;
  affine.row(2) << 0.0, 0.0, 0.0, 1.0;
  EXPECT_FALSE(LineTriangulator(affine, Pr).ok());
  EXPECT_FALSE(LineTriangulator(affine, Pr).meet(CameraSide::left, u, plane, p));
}

TEST(EpipolarGeometry, TrueCorrespondencesSatisfyTheFundamentalMatrix) {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.02;
  const auto rig = make_rig(ro);
  const StereoModel oracle = testing::oracle_model(rig);
  const Eigen::Matrix3d F = fundamental_matrix(oracle);
  EXPECT_NEAR(F.norm(), 1.0, 1e-12);
  EXPECT_NEAR(F.determinant(), 0.0, 1e-12);
  SweepOptions o;
  o.positions = 100;
  for (const auto& s : sweep(rig, o)) {
    const Vec2 l = undistort_observed(oracle, CameraSide::left, s.left_px);
    const Vec2 r = undistort_observed(oracle, CameraSide::right, s.right_px);
    // Distance of the right point to the epipolar line of the left point.
    const Eigen::Vector3d line = F * l.homogeneous();
    EXPECT_LT(std::abs(line.dot(r.homogeneous())) / line.head<2>().norm(), 1e-6);
  }
}

TEST(EpipolarGeometry, SdltFundamentalMatrixIsExactOnAParallelRig) {
  RigOptions ro;
  ro.misaligned = false;
  const auto rig = make_rig(ro);
  const auto cal = calibrate_sdlt(sweep(rig, {}), rig.image);
  ASSERT_TRUE(cal.ok());
  const Eigen::Matrix3d F = fundamental_matrix(cal.model);
  SweepOptions o;
  o.positions = 100;
  for (const auto& s : sweep(rig, o)) {
    const Eigen::Vector3d line = F * s.left_px.homogeneous();
    EXPECT_LT(std::abs(line.dot(s.right_px.homogeneous())) / line.head<2>().norm(), 1e-5);
  }
}

TEST(ModelProjection, PredictedPixelsAreTheObservedPixels) {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.02;
  const auto rig = make_rig(ro);
  StereoModel dlt = dlt_of(rig);
  dlt.correction_left = testing::correction_of(rig.left);
  dlt.correction_right = testing::correction_of(rig.right);
  SweepOptions o;
  o.positions = 50;
  for (const auto& s : sweep(rig, o)) {
    for (const StereoModel& m : {dlt, testing::oracle_model(rig)}) {
      const auto p = project_model(m, torso_point(s));
      ASSERT_TRUE(p);
      EXPECT_LT((p->first - s.left_px).norm(), 1e-6);
      EXPECT_LT((p->second - s.right_px).norm(), 1e-6);
    }
  }
}

TEST(ModelProjection, UndistortObservedIsTheIdentityForALinearModelWithoutCorrection) {
  const StereoModel m = dlt_of(make_rig());
  const Vec2 px(12.25, 470.5);
  EXPECT_EQ(undistort_observed(m, CameraSide::left, px), px);
  EXPECT_EQ(distort_ideal(m, CameraSide::right, px), px);
  RigOptions ro;
  ro.k1_left = 0.05;
  const StereoModel r = testing::oracle_model(make_rig(ro));
  const Vec2 u = undistort_observed(r, CameraSide::left, px);
  EXPECT_GT((u - px).norm(), 1.0);
  EXPECT_LT((distort_ideal(r, CameraSide::left, u) - px).norm(), 1e-6);
}

}  // namespace
}  // namespace tdh::vision
