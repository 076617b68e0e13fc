#include "tdh/vision/calibration.hpp"

#include "calibration_fixture.hpp"
#include "tdh/vision/triangulation.hpp"

#include <gtest/gtest.h>

namespace tdh::vision {
namespace {

using testing::make_rig;
using testing::RigOptions;
using testing::sweep;
using testing::SweepOptions;

// RMS of the 2-D reprojection error of one camera's H over the samples.
double reprojection_rms(const Mat34& H, std::span<const CalibrationSample> s, bool left,
                        const std::optional<DistortionCorrection>& corr = std::nullopt) {
  double sum = 0.0;
  for (const auto& x : s) {
    const Vec2 obs = apply_correction(corr, left ? x.left_px : x.right_px);
    const Vec2 pred = (H * torso_point(x).homogeneous()).hnormalized();
    sum += (pred - obs).squaredNorm();
  }
  return std::sqrt(sum / static_cast<double>(s.size()));
}

Mat34 normalised(const Mat34& P) { return P / P(2, 3); }

TEST(Dlt, RecoversTheTrueProjectionFromNoiseFreeSamples) {
  const auto rig = make_rig();
  const auto samples = sweep(rig, {});
  ASSERT_EQ(samples.size(), 4500u);
  const auto r = calibrate_dlt(samples, rig.image);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.model.method, ModelMethod::dlt);
  EXPECT_EQ(r.model.figures.samples, 4500);
  EXPECT_LT(reprojection_rms(r.model.H_left, samples, true), 1e-6);
  EXPECT_LT(reprojection_rms(r.model.H_right, samples, false), 1e-6);
  const Mat34 truth = normalised(rig.left.projection_matrix());
  EXPECT_LT((r.model.H_left - truth).norm() / truth.norm(), 1e-8);
}

TEST(Dlt, SamplesCapturedAtAnyTorsoAngleGiveTheSameModel) {
  // The cameras turn with the torso: calibration is in {1} (eq. 4-2).
  const auto rig = make_rig();
  SweepOptions o;
  o.theta1_min_rad = -27.8 * testing::kDeg;
  o.theta1_max_rad = 5.6 * testing::kDeg;
  const auto turned = sweep(rig, o);
  const auto r = calibrate_dlt(turned, rig.image);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT((r.model.H_left - normalised(rig.left.projection_matrix())).norm(), 1e-7 * r.model.H_left.norm());
}

TEST(Dlt, CorrectionMakesADistortedRigLinearAgain) {
  RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.020;
  const auto rig = make_rig(ro);
  const auto samples = sweep(rig, {});
  const auto plain = calibrate_dlt(samples, rig.image);
  const DistortionCorrection cl = testing::correction_of(rig.left), cr = testing::correction_of(rig.right);
  const auto corrected = calibrate_dlt(samples, rig.image, cl, cr);
  ASSERT_TRUE(plain.ok() && corrected.ok());
  // Without correction the linear model cannot follow the lens. Over the
  // calibration volume (which covers the image centre more than its edges)
  // the DLT absorbs most of it: about 0.02 px RMS remain.
  const double plain_rms = reprojection_rms(plain.model.H_left, samples, true);
  EXPECT_GT(plain_rms, 0.01);
  EXPECT_LT(reprojection_rms(corrected.model.H_left, samples, true, cl), 1e-6);
  ASSERT_TRUE(corrected.model.correction_left.has_value());
  EXPECT_DOUBLE_EQ(corrected.model.correction_left->dist.k1, 0.018);
}

TEST(Dlt, AccumulatorsSplitOverTheSweepMergeToTheOneShotModel) {
  const auto rig = make_rig();
  SweepOptions o;
  o.pixel_sigma_px = 0.15;
  const auto samples = sweep(rig, o);
  StereoCalibrationAccumulator all, a, b;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    all.add(samples[i]);
    (i % 3 == 0 ? a : b).add(samples[i]);
  }
  a += b;
  EXPECT_EQ(a.samples(), all.samples());
  const auto m1 = solve_dlt(all, rig.image), m2 = solve_dlt(a, rig.image);
  ASSERT_TRUE(m1.ok() && m2.ok());
  EXPECT_LT((m1.model.H_left - m2.model.H_left).norm(), 1e-9 * m1.model.H_left.norm());
  const auto s1 = solve_sdlt(all, rig.image), s2 = solve_sdlt(a, rig.image);
  ASSERT_TRUE(s1.ok() && s2.ok());
  EXPECT_LT((s1.model.H - s2.model.H).norm(), 1e-9 * s1.model.H.norm());
}

// The accumulators keep block moments; they must equal the sums of the rows
// the thesis writes (eq. 3-24 for the DLT, eq. 3-33 for the SDLT).
TEST(Dlt, BlockAccumulationEqualsTheRowsOfEq3_24) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 100;
  o.pixel_sigma_px = 0.3;
  const auto samples = sweep(rig, o);
  DltAccumulator dlt;
  SdltAccumulator sdlt;
  LsAccumulator<11> rows11;
  LsAccumulator<18> rows18;
  for (const auto& s : samples) {
    const Vec3 p = torso_point(s);
    dlt.add(p, s.left_px);
    sdlt.add(p, s.left_px, s.right_px);
    const double u = s.left_px.x(), v = s.left_px.y();
    LsAccumulator<11>::Row a, b;
    a << p.x(), p.y(), p.z(), 1, 0, 0, 0, 0, -u * p.x(), -u * p.y(), -u * p.z();
    b << 0, 0, 0, 0, p.x(), p.y(), p.z(), 1, -v * p.x(), -v * p.y(), -v * p.z();
    rows11.add_row(a, u);
    rows11.add_row(b, v);
    rows11.add_point(p);
    const double xl = s.left_px.x(), xr = s.right_px.x(), y = 0.5 * (s.left_px.y() + s.right_px.y());
    LsAccumulator<18>::Row r1 = LsAccumulator<18>::Row::Zero(), r2 = r1, r3 = r1;
    r1 << p.x(), p.y(), p.z(), 1, 0, 0, 0, 0, -xl * p.x(), -xl * p.y(), -xl * p.z(), 0, 0, 0, 0, 0, 0, 0;
    r2 << 0, 0, 0, 0, p.x(), p.y(), p.z(), 1, -y * p.x(), -y * p.y(), -y * p.z(), 0, 0, 0, 0, -y * p.x(), -y * p.y(),
        -y * p.z();
    r3 << 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, p.x(), p.y(), p.z(), 1, -xr * p.x(), -xr * p.y(), -xr * p.z();
    rows18.add_row(r1, xl);
    rows18.add_row(r2, 2.0 * y);
    rows18.add_row(r3, xr);
    rows18.add_point(p);
  }
  const auto l11 = dlt.least_squares();
  EXPECT_LT((l11.normal_matrix() - rows11.normal_matrix()).norm(), 1e-12 * rows11.normal_matrix().norm());
  EXPECT_LT((l11.normal_rhs() - rows11.normal_rhs()).norm(), 1e-12 * rows11.normal_rhs().norm());
  EXPECT_EQ(l11.rows(), rows11.rows());
  const auto l18 = sdlt.least_squares();
  EXPECT_LT((l18.normal_matrix() - rows18.normal_matrix()).norm(), 1e-12 * rows18.normal_matrix().norm());
  EXPECT_LT((l18.normal_rhs() - rows18.normal_rhs()).norm(), 1e-12 * rows18.normal_rhs().norm());
  EXPECT_NEAR(l18.solve().rss, rows18.solve().rss, 1e-6 * rows18.solve().rss);
}

TEST(HartleyDlt, AgreesWithThePlainDltOnCleanData) {
  const auto rig = make_rig();
  const auto samples = sweep(rig, {});
  const auto plain = calibrate_dlt(samples, rig.image);
  const auto hartley = calibrate_dlt_hartley(samples, rig.image);
  ASSERT_TRUE(plain.ok() && hartley.ok()) << hartley.reason;
  EXPECT_LT((plain.model.H_left - hartley.model.H_left).norm() / plain.model.H_left.norm(), 1e-8);
  EXPECT_LT((plain.model.H_right - hartley.model.H_right).norm() / plain.model.H_right.norm(), 1e-8);
  EXPECT_LT(reprojection_rms(hartley.model.H_right, samples, false), 1e-6);
}

TEST(HartleyDlt, IsNoWorseThanThePlainDltWithNoise) {
  const auto rig = make_rig();
  SweepOptions o;
  o.pixel_sigma_px = 0.5;
  o.positions = 300;
  const auto samples = sweep(rig, o);
  SweepOptions clean_o = o;
  clean_o.pixel_sigma_px = 0.0;
  const auto truth = sweep(rig, clean_o);  // same positions, true pixels
  const auto plain = calibrate_dlt(samples, rig.image);
  const auto hartley = calibrate_dlt_hartley(samples, rig.image);
  ASSERT_TRUE(plain.ok() && hartley.ok());
  // Reprojection of the true points against their true pixels: the model error alone.
  const double e_plain = reprojection_rms(plain.model.H_left, truth, true);
  const double e_hartley = reprojection_rms(hartley.model.H_left, truth, true);
  EXPECT_LT(e_hartley, 1.02 * e_plain) << "plain " << e_plain << " hartley " << e_hartley;
  EXPECT_LT(e_hartley, 0.1);  // 0.5 px noise averaged over 1200 points
}

TEST(Sdlt, IsExactOnAParallelRig) {
  RigOptions ro;
  ro.misaligned = false;
  const auto rig = make_rig(ro);
  const auto samples = sweep(rig, {});
  const auto r = calibrate_sdlt(samples, rig.image);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.model.method, ModelMethod::sdlt);
  EXPECT_DOUBLE_EQ(r.model.H(2, 3), 1.0);
  EXPECT_DOUBLE_EQ(r.model.H(4, 3), 1.0);
  double worst = 0.0;
  for (const auto& s : samples) {
    const auto p = project_model(r.model, torso_point(s));
    ASSERT_TRUE(p);
    worst = std::max({worst, (p->first - s.left_px).norm(), (p->second - s.right_px).norm()});
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(Sdlt, AbsorbsASmallMisalignmentWithASubPixelResidual) {
  const auto rig = make_rig();  // y_l and y_r differ slightly
  const auto samples = sweep(rig, {});
  const auto r = calibrate_sdlt(samples, rig.image);
  ASSERT_TRUE(r.ok());
  double sum = 0.0, ydiff = 0.0;
  for (const auto& s : samples) {
    const auto p = project_model(r.model, torso_point(s));
    sum += (p->first - s.left_px).squaredNorm() + (p->second - s.right_px).squaredNorm();
    ydiff = std::max(ydiff, std::abs(s.left_px.y() - s.right_px.y()));
  }
  const double rms = std::sqrt(sum / (2.0 * static_cast<double>(samples.size())));
  EXPECT_GT(ydiff, 1.0);  // the rig really is misaligned
  EXPECT_LT(rms, 0.6 * ydiff);
}

}  // namespace
}  // namespace tdh::vision
