#include "tdh/vision/refine.hpp"

#include "calibration_fixture.hpp"
#include "tdh/vision/evaluation.hpp"

#include <gtest/gtest.h>

#include <cmath>


namespace tdh::vision {
namespace {

using testing::make_rig;
using testing::RigOptions;
using testing::sweep;
using testing::SweepOptions;

RigOptions distorted() {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.020;
  return ro;
}

TEST(DecomposeProjection, RecoversIntrinsicsAndPoseOfATrueCamera) {
  const auto rig = make_rig();
  for (double scale : {1.0, -3.5, 1e-3}) {
    const auto cam = decompose_projection(scale * rig.right.projection_matrix());
    ASSERT_TRUE(cam) << scale;
    EXPECT_NEAR(cam->fx, 875.0, 1e-9);
    EXPECT_NEAR(cam->fy, 875.0, 1e-9);
    EXPECT_NEAR(cam->cx, 322.0, 1e-9);
    EXPECT_NEAR(cam->cy, 241.0, 1e-9);
    EXPECT_LT((cam->R - rig.right.R).norm(), 1e-12);
    EXPECT_NEAR(cam->R.determinant(), 1.0, 1e-12);
    EXPECT_LT((cam->t - rig.right.t).norm(), 1e-12);
    EXPECT_EQ(cam->dist.k1, 0.0);
  }
  EXPECT_FALSE(decompose_projection(Mat34::Zero()));
}

// Projection of p by cam with parameter k of the 12 moved by s.
Vec2 perturbed_projection(const PinholeCamera& cam, const Vec3& p, int k, double s) {
  PinholeCamera c = cam;
  switch (k) {
    case 0: c.fx += s; break;
    case 1: c.fy += s; break;
    case 2: c.cx += s; break;
    case 3: c.cy += s; break;
    case 4: c.dist.k1 += s; break;
    case 5: c.dist.k2 += s; break;
    case 6:
    case 7:
    case 8: c.R = Eigen::AngleAxisd(s, Vec3::Unit(k - 6)).toRotationMatrix() * cam.R; break;
    default: c.t(k - 9) += s; break;
  }
  const auto q = project(c, p);
  return q ? *q : Vec2(1e9, 1e9);
}

TEST(ReprojectionJacobian, MatchesFiniteDifferences) {
  RigOptions ro = distorted();
  ro.k2_left = 0.01;
  const PinholeCamera cam = make_rig(ro).left;
  const Vec3 p(0.3, -0.2, 1.9);
  Vec2 pred;
  Jacobian2x12 J;
  ASSERT_TRUE(reprojection_jacobian(cam, p, &pred, &J));
  EXPECT_LT((pred - *project(cam, p)).norm(), 1e-12);
  for (int k = 0; k < 12; ++k) {
    const double h = k < 4 ? 1e-4 : 1e-7;
    const Vec2 fd = (perturbed_projection(cam, p, k, h) - perturbed_projection(cam, p, k, -h)) / (2.0 * h);
    EXPECT_LT((fd - J.col(k)).norm(), 1e-5 * std::max(1.0, J.col(k).norm())) << "parameter " << k;
  }
  EXPECT_FALSE(reprojection_jacobian(cam, Vec3(0, -5, -3), &pred, &J));
}

TEST(Refine, NoiseFreeDataGiveTheTrueCamerasBack) {
  const auto rig = make_rig(distorted());
  SweepOptions o;
  o.positions = 400;
  const auto samples = sweep(rig, o);
  const RefineResult r = refine_stereo(samples, rig.image);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.model.method, ModelMethod::refined);
  EXPECT_NEAR(r.model.left.dist.k1, 0.018, 1e-6);
  EXPECT_NEAR(r.model.right.dist.k1, 0.020, 1e-6);
  EXPECT_NEAR(r.model.left.fx, 875.0, 1e-3);
  EXPECT_LT(r.model.figures.rms_reproj_px, 1e-5);
  EXPECT_EQ(r.model.figures.inliers, static_cast<long>(samples.size()));
}

// The sweep's noise floor: RMS of the 2-D residual norm = sigma sqrt(2).
constexpr double kSigma = 0.15;

TEST(Refine, EstimatesRadialDistortionInSituAtTheNoiseFloor) {
  // 5 px of distortion at the image corners: what the in-situ sweep can see
  // (it covers the middle of the image, where 1-2 px edge distortion leaves
  // k1 within about 15% only; see RefineOptions::estimate_k2).
  RigOptions ro;
  ro.k1_left = 0.06;
  ro.k1_right = 0.066;
  const auto rig = make_rig(ro);
  SweepOptions o;
  o.pixel_sigma_px = kSigma;
  const auto samples = sweep(rig, o);
  const RefineResult r = refine_stereo(samples, rig.image);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_NEAR(r.model.left.dist.k1, 0.06, 0.006);
  EXPECT_NEAR(r.model.right.dist.k1, 0.066, 0.0066);
  EXPECT_EQ(r.model.left.dist.k2, 0.0);
  EXPECT_NEAR(r.model.left.fx, 875.0, 875.0 * 0.01);
  EXPECT_NEAR(r.model.figures.rms_reproj_px, kSigma * std::sqrt(2.0), 0.02);
  EXPECT_GT(r.model.figures.inliers, static_cast<long>(0.99 * static_cast<double>(samples.size())));
  // The plain DLT on the same samples cannot model the lens: measured 0.223 px
  // against the refined 0.212 px (the DLT absorbs most of it over this volume).
  const auto dlt = calibrate_dlt(samples, rig.image);
  ASSERT_TRUE(dlt.ok());
  EXPECT_GT(evaluate(dlt.model, samples).rms_reproj_px, r.model.figures.rms_reproj_px + 0.005);
}

struct AccuracyCase {
  double oracle, refined, dlt, sdlt;
};

// Mean Euclidean 3-D error on a held-out sweep, for models calibrated on `calib`.
AccuracyCase accuracy(const StereoRig& rig, std::span<const CalibrationSample> calib,
                      std::span<const CalibrationSample> val) {
  const auto refined = refine_stereo(calib, rig.image);
  const auto dlt = calibrate_dlt(calib, rig.image);
  const auto sdlt = calibrate_sdlt(calib, rig.image);
  EXPECT_TRUE(refined.ok() && dlt.ok() && sdlt.ok());
  return {evaluate(testing::oracle_model(rig), val).mae_ed_m, evaluate(refined.model, val).mae_ed_m,
          evaluate(dlt.model, val).mae_ed_m, evaluate(sdlt.model, val).mae_ed_m};
}

TEST(Refine, MatchesTheOracleOnTheDefaultRig) {
  const auto rig = make_rig(distorted());
  SweepOptions o;
  o.pixel_sigma_px = kSigma;
  SweepOptions v = o;
  v.seed = 11;
  v.positions = 500;
  const auto a = accuracy(rig, sweep(rig, o), sweep(rig, v));
  // Measured: oracle 2.37 mm, refined within 0.1%, DLT and SDLT within 1%.
  EXPECT_LT(a.refined, 1.01 * a.oracle);
  EXPECT_LT(a.dlt, 1.05 * a.oracle);
  EXPECT_LT(a.sdlt, 1.05 * a.oracle);
  EXPECT_LE(a.refined, a.dlt);
}

TEST(Refine, ThreePercentOutliersDoNotPullTheRefinedModel) {
  const auto rig = make_rig(distorted());
  SweepOptions o;
  o.pixel_sigma_px = kSigma;
  o.outlier_fraction = 0.03;
  const auto dirty = sweep(rig, o);
  SweepOptions v;
  v.seed = 11;
  v.positions = 500;
  v.pixel_sigma_px = kSigma;
  const auto val = sweep(rig, v);
  const auto a = accuracy(rig, dirty, val);
  // Measured: the refined model stays at the oracle (+0.1%); the linear
  // methods lose about 40-50% (their least squares has no robust loss).
  EXPECT_LT(a.refined, 1.05 * a.oracle);
  EXPECT_GT(a.dlt, 1.3 * a.oracle);
  EXPECT_GT(a.sdlt, 1.3 * a.oracle);
  const auto r = refine_stereo(dirty, rig.image);
  // About 3% of samples carry an outlier; the robust fit flags them and keeps
  // the inlier RMS at the noise floor.
  const double kept = static_cast<double>(r.model.figures.inliers) / static_cast<double>(dirty.size());
  EXPECT_GT(kept, 0.95);
  EXPECT_LT(kept, 0.975);
  EXPECT_NEAR(r.model.figures.rms_reproj_px, kSigma * std::sqrt(2.0), 0.02);
}

// A sweep whose forward-kinematics positions do not know the arm sag: the
// LEDs really are `drop` lower than the samples say (thesis 6.1.5). As on the
// TDH arm the radial slide reaches out along y and carries a 1 m arm that
// swings sideways: d2 = y - sqrt(1 - x^2) (+ 0.5 m). That d2 is not an affine
// function of the position is what separates the sag from the cameras' pose
// (a sag linear in an affine d2 is a shear, which the cameras partly absorb).
struct SaggingSweep {
  std::vector<CalibrationSample> fk;  // what the box records
  std::vector<CalibrationSample> truth;
};
SaggingSweep sagging(const StereoRig& rig, const SweepOptions& o, const ArmSag& sag) {
  SaggingSweep out;
  out.truth = sweep(rig, o);
  for (auto& s : out.truth) {
    const Vec3 p = base_to_torso(s.theta1_rad, s.p0);
    s.d2_m = p.y() - std::sqrt(1.0 - p.x() * p.x()) + 0.5;
    CalibrationSample f = s;
    f.p0.z() += sag.drop_m(s.d2_m);
    out.fk.push_back(f);
  }
  return out;
}

TEST(Refine, EstimatesTheArmSagWithTheCamerasAndReachesTheOracle) {
  const auto rig = make_rig(distorted());
  SweepOptions o;
  o.pixel_sigma_px = kSigma;
  ArmSag sag;
  sag.reference_d2_m = 1.4;
  sag.drop_per_m = 0.0091;  // the default world's 10 mm over 1.1 m
  const auto data = sagging(rig, o, sag);
  SweepOptions v = o;
  v.seed = 11;
  v.positions = 500;
  const auto val = sweep(rig, v);
  RefineOptions ro;
  ro.arm_sag_reference_d2_m = sag.reference_d2_m;
  const auto r = refine_stereo(data.fk, rig.image, ro);
  ASSERT_TRUE(r.ok()) << r.reason;
  ASSERT_TRUE(r.model.arm_sag);
  EXPECT_EQ(r.model.arm_sag->reference_d2_m, 1.4);
  EXPECT_NEAR(r.model.arm_sag->drop_per_m, sag.drop_per_m, 0.03 * sag.drop_per_m);
  const double oracle = evaluate(testing::oracle_model(rig), val).mae_ed_m;
  // Measured 103 %: this sweep's d2 is only mildly non-affine (x within
  // +-0.4 m of a 1 m arm); the default world's sweep gives 101 %.
  EXPECT_LT(evaluate(r.model, val).mae_ed_m, 1.05 * oracle);
  // Without the estimate the physical cameras cannot absorb the sag's shear.
  RefineOptions off = ro;
  off.estimate_arm_sag = false;
  const auto plain = refine_stereo(data.fk, rig.image, off);
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain.model.arm_sag);
  EXPECT_GT(evaluate(plain.model, val).mae_ed_m, 1.2 * oracle);
  // The held-out check of the service compares against FK lowered by the
  // model's own sag: the sagging FK positions then test at the noise floor.
  EXPECT_LT(evaluate(r.model, data.fk).mae_ed_m, 1.02 * evaluate(testing::oracle_model(rig), data.truth).mae_ed_m);
}

TEST(Refine, ArmSagIsNotEstimatedWithoutD2OrWithoutRadialMotion) {
  const auto rig = make_rig(distorted());
  SweepOptions o;
  o.pixel_sigma_px = kSigma;
  const auto no_d2 = sweep(rig, o);
  const auto a = refine_stereo(no_d2, rig.image);
  ASSERT_TRUE(a.ok());
  EXPECT_FALSE(a.model.arm_sag);
  EXPECT_NE(a.arm_sag_note.find("no d2"), std::string::npos) << a.arm_sag_note;
  auto still = no_d2;
  for (auto& s : still) s.d2_m = 0.9 + 1e-4 * s.p0.x();
  const auto b = refine_stereo(still, rig.image);
  ASSERT_TRUE(b.ok());
  EXPECT_FALSE(b.model.arm_sag);
  EXPECT_NE(b.arm_sag_note.find("less than"), std::string::npos) << b.arm_sag_note;
}

TEST(Refine, OptionsAreHonoured) {
  // Fewer iterations and rounds change the result on data that start far
  // from the minimum (distortion estimated from a distortion-free DLT).
  const auto rig = make_rig(distorted());
  SweepOptions o;
  o.pixel_sigma_px = kSigma;
  const auto data = sweep(rig, o);
  const auto full = refine_stereo(data, rig.image);
  RefineOptions one;
  one.max_iterations = 1;
  one.robust_rounds = 1;
  const auto shallow = refine_stereo(data, rig.image, one);
  ASSERT_TRUE(full.ok() && shallow.ok());
  EXPECT_EQ(shallow.left.iterations, 1);
  EXPECT_GT(full.left.iterations, 3);
  EXPECT_GT(std::abs(full.model.left.dist.k1 - shallow.model.left.dist.k1), 1e-4);
  RefineOptions k2;
  k2.estimate_k2 = true;
  EXPECT_EQ(full.model.left.dist.k2, 0.0);
  EXPECT_NE(refine_stereo(data, rig.image, k2).model.left.dist.k2, 0.0);
}

TEST(Refine, TooFewSamplesAreRefused) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 1;
  const auto r = refine_stereo(sweep(rig, o), rig.image);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status, RefineStatus::too_few_points);
  EXPECT_NE(r.reason.find("initial DLT"), std::string::npos) << r.reason;
}

}  // namespace
}  // namespace tdh::vision
