// The weak-perspective (affine) stereo model of thesis 6.1.6: u = A X + b per
// camera (eqs. 2-2 and 2-3 without the scale factors), solved by the
// iterative least squares of 3.3.3 and triangulated from the four image
// coordinates.
#include "calibration_fixture.hpp"
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/triangulation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace tdh::vision {
namespace {

using testing::make_rig;
using testing::sweep;
using testing::SweepOptions;

// The weak perspective of a pinhole camera about depth z0: every point is
// taken at that depth, u = K2 (R2 X + t2) / z0 + c (K2, R2, t2: the first two
// rows). A true affine camera, close to the fixture's rig.
Mat34 weak_perspective(const PinholeCamera& c, double z0) {
  Mat34 h = Mat34::Zero();
  const Eigen::Matrix2d k2 = Eigen::Vector2d(c.fx, c.fy).asDiagonal();
  h.leftCols<3>().topRows<2>() = k2 * c.R.topRows<2>() / z0;
  h.col(3).head<2>() = k2 * c.t.head<2>() / z0 + Vec2(c.cx, c.cy);
  h(2, 3) = 1.0;
  return h;
}

struct AffineRig {
  Mat34 left, right;
};

AffineRig affine_rig() {
  const auto rig = make_rig();
  // The sweep's centre is about 2.3 m from the cameras.
  return {weak_perspective(rig.left, 2.3), weak_perspective(rig.right, 2.25)};
}

// The fixture's sweep positions with pixels of the affine cameras.
std::vector<CalibrationSample> affine_samples(const AffineRig& a, SweepOptions o = {}) {
  auto s = sweep(make_rig(), o);
  for (auto& x : s) {
    const Vec3 p1 = torso_point(x);
    x.left_px = (a.left * p1.homogeneous()).head<2>();
    x.right_px = (a.right * p1.homogeneous()).head<2>();
  }
  return s;
}

TEST(Affine, IsExactOnNoiseFreeSamplesOfATrueAffineCamera) {
  const AffineRig truth = affine_rig();
  SweepOptions o;
  o.theta1_min_rad = -27.8 * testing::kDeg;  // captured while the torso turns: the model lives in {1}
  o.theta1_max_rad = 5.6 * testing::kDeg;
  const auto samples = affine_samples(truth, o);
  ASSERT_EQ(samples.size(), 4500u);
  const ImageSize image;
  const CalibrationResult r = calibrate_affine(samples, image);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.model.method, ModelMethod::affine);
  EXPECT_EQ(r.model.figures.samples, 4500);
  EXPECT_LT((r.model.H_left - truth.left).norm() / truth.left.norm(), 1e-9);
  EXPECT_LT((r.model.H_right - truth.right).norm() / truth.right.norm(), 1e-9);
  EXPECT_EQ(r.model.H_left.row(2), Eigen::RowVector4d(0, 0, 0, 1));
  double worst_px = 0.0, worst_m = 0.0;
  for (const auto& s : samples) {
    const auto p = project_model(r.model, torso_point(s));
    ASSERT_TRUE(p);
    worst_px = std::max({worst_px, (p->first - s.left_px).norm(), (p->second - s.right_px).norm()});
    const Triangulation t = triangulate(r.model, s.left_px, s.right_px);
    ASSERT_TRUE(t.ok()) << to_string(t.status);
    worst_m = std::max(worst_m, (t.p1 - torso_point(s)).norm());
  }
  EXPECT_LT(worst_px, 1e-7);
  EXPECT_LT(worst_m, 1e-9);
}

TEST(Affine, FourPointsInGeneralPositionAreEnough) {
  const AffineRig truth = affine_rig();
  SweepOptions o;
  o.positions = 1;  // four LEDs over one tool position: a tetrahedron only if they are not collinear
  auto s = affine_samples(truth, o);
  ASSERT_EQ(s.size(), 4u);
  s[1].p0.x() += 0.2;  // lift the four LEDs off their common vertical line and plane
  s[2].p0.y() += 0.15;
  for (auto& x : s) {
    const Vec3 p1 = torso_point(x);
    x.left_px = (truth.left * p1.homogeneous()).head<2>();
    x.right_px = (truth.right * p1.homogeneous()).head<2>();
  }
  const CalibrationResult r = calibrate_affine(s, ImageSize{});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT((r.model.H_left - truth.left).norm() / truth.left.norm(), 1e-9);
}

// The affine rows are a subset of the DLT's (eq. 3-24 without the -u X, -v X
// terms): the stereo accumulator's DLT sums give the same model as the affine
// accumulator, split sweeps merge, and the block sums equal the rows.
TEST(Affine, DltSumsMergedSweepsAndRowByRowSumsGiveOneModel) {
  const auto rig = make_rig();
  SweepOptions o;
  o.pixel_sigma_px = 0.15;
  const auto samples = sweep(rig, o);
  StereoCalibrationAccumulator stereo;
  AffineAccumulator l, r, a, b;
  LsAccumulator<8> rows;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const auto& s = samples[i];
    stereo.add(s);
    const Vec3 p = torso_point(s);
    l.add(p, s.left_px);
    r.add(p, s.right_px);
    (i % 3 == 0 ? a : b).add(p, s.left_px);
    LsAccumulator<8>::Row ru, rv;
    ru << p.x(), p.y(), p.z(), 1, 0, 0, 0, 0;
    rv << 0, 0, 0, 0, p.x(), p.y(), p.z(), 1;
    rows.add_row(ru, s.left_px.x());
    rows.add_row(rv, s.left_px.y());
    rows.add_point(p);
  }
  a += b;
  const CalibrationResult own = solve_affine(l, r, rig.image);
  const CalibrationResult from_dlt = solve_affine(stereo, rig.image);
  ASSERT_TRUE(own.ok() && from_dlt.ok()) << own.reason << from_dlt.reason;
  EXPECT_LT((own.model.H_left - from_dlt.model.H_left).norm(), 1e-12 * own.model.H_left.norm());
  EXPECT_LT((own.model.H_right - from_dlt.model.H_right).norm(), 1e-12 * own.model.H_right.norm());
  EXPECT_EQ(a.samples(), l.samples());
  EXPECT_LT((a.solve().H - l.solve().H).norm(), 1e-9 * l.solve().H.norm());
  const LsAccumulator<8> blocks = l.least_squares();
  EXPECT_LT((blocks.normal_matrix() - rows.normal_matrix()).norm(), 1e-12 * rows.normal_matrix().norm());
  EXPECT_LT((blocks.normal_rhs() - rows.normal_rhs()).norm(), 1e-12 * rows.normal_rhs().norm());
  EXPECT_EQ(blocks.rows(), rows.rows());
  EXPECT_NEAR(l.solve().rms_px, rows.solve().rms(), 1e-9);
}

// The perspective the affine model drops is what it cannot fit: on the
// fixture's pinhole rig, noise-free, the DLT is exact and the affine model
// is pixels and millimetres off.
TEST(Affine, OnAPinholeRigItMissesThePerspectiveTheDltFits) {
  const auto rig = make_rig();
  const auto samples = sweep(rig, {});
  const CalibrationResult aff = calibrate_affine(samples, rig.image);
  const CalibrationResult dlt = calibrate_dlt(samples, rig.image);
  ASSERT_TRUE(aff.ok() && dlt.ok());
  double aff_px = 0.0, aff_m = 0.0, dlt_m = 0.0;
  for (const auto& s : samples) {
    const auto p = project_model(aff.model, torso_point(s));
    aff_px += (p->first - s.left_px).squaredNorm() + (p->second - s.right_px).squaredNorm();
    aff_m += (triangulate(aff.model, s.left_px, s.right_px).p1 - torso_point(s)).norm();
    dlt_m += (triangulate(dlt.model, s.left_px, s.right_px).p1 - torso_point(s)).norm();
  }
  const double n = static_cast<double>(samples.size());
  EXPECT_GT(std::sqrt(aff_px / (2.0 * n)), 1.0);
  EXPECT_GT(aff_m / n, 0.005);
  EXPECT_LT(dlt_m / n, 1e-9);
}

TEST(Affine, RefusesTooFewPointsADegenerateSpreadAndNaN) {
  const AffineRig truth = affine_rig();
  const auto samples = affine_samples(truth);
  const ImageSize image;

  const std::vector<CalibrationSample> three(samples.begin(), samples.begin() + 3);
  CalibrationResult r = calibrate_affine(three, image);
  EXPECT_EQ(r.status, LsStatus::too_few_points);
  EXPECT_EQ(r.reason, "left camera: only 3 calibration points; at least 4 are needed");

  // One LED height: a single plane of constant height spans no volume.
  std::vector<CalibrationSample> one_height;
  for (const auto& s : samples) {
    if (std::abs(s.p0.z() - 0.085) < 1e-9) one_height.push_back(s);
  }
  ASSERT_GT(one_height.size(), 100u);
  r = calibrate_affine(one_height, image);
  EXPECT_EQ(r.status, LsStatus::single_height) << r.reason;

  // A tilted plane: every height, but no volume.
  std::vector<CalibrationSample> plane = samples;
  for (auto& s : plane) s.p0.y() = 1.5 + 2.0 * (s.p0.z() - 0.085);
  r = calibrate_affine(plane, image);
  EXPECT_EQ(r.status, LsStatus::coplanar_points) << r.reason;
  EXPECT_NE(r.reason.find("lie on one plane"), std::string::npos);

  std::vector<CalibrationSample> nan = samples;
  nan[17].right_px.x() = std::numeric_limits<double>::quiet_NaN();
  r = calibrate_affine(nan, image);
  EXPECT_EQ(r.status, LsStatus::invalid_input);
  EXPECT_EQ(r.reason.rfind("right camera: ", 0), 0u) << r.reason;

  // Two cameras along one direction: each camera is fine, the pair has no depth.
  std::vector<CalibrationSample> same = samples;
  for (auto& s : same) s.right_px = s.left_px + Vec2(40.0, 0.0);
  r = calibrate_affine(same, image);
  EXPECT_EQ(r.status, LsStatus::ill_conditioned);
  EXPECT_NE(r.reason.find("view along one direction"), std::string::npos) << r.reason;

  StereoModel m = calibrate_affine(samples, image).model;
  EXPECT_EQ(triangulate(m, Vec2(std::nan(""), 0.0), Vec2(1.0, 2.0)).status, TriangulationStatus::invalid_input);
}

}  // namespace
}  // namespace tdh::vision
