#include "tdh/vision/evaluation.hpp"

#include "calibration_fixture.hpp"

#include <gtest/gtest.h>

namespace tdh::vision {
namespace {

using testing::make_rig;
using testing::sweep;
using testing::SweepOptions;

TEST(Evaluation, TheTrueModelOnCleanPixelsHasNoError) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 200;
  o.theta1_min_rad = -27.8 * testing::kDeg;
  o.theta1_max_rad = 5.6 * testing::kDeg;
  const auto samples = sweep(rig, o);
  const AccuracyFigures f = evaluate(testing::oracle_model(rig), samples);
  EXPECT_EQ(f.n, static_cast<long>(samples.size()));
  EXPECT_EQ(f.failed, 0);
  EXPECT_LT(f.max_ed_m, 1e-9);
  EXPECT_LT(f.rms_reproj_px, 1e-9);
}

TEST(Evaluation, FiguresAreTheThesisStatisticsOfTheErrors) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 50;
  auto samples = sweep(rig, o);
  // Known positions off by +1 cm in x0 for every sample and -3 cm in z0 for
  // one in five: the errors are then exactly -1 cm and +3 cm.
  for (std::size_t i = 0; i < samples.size(); ++i) {
    samples[i].p0.x() += 0.01;
    if (i % 5 == 0) samples[i].p0.z() -= 0.03;
  }
  const auto errors = triangulate_samples(testing::oracle_model(rig), samples);
  ASSERT_EQ(errors.size(), samples.size());
  EXPECT_NEAR(errors[0].error_m.x(), -0.01, 1e-9);
  EXPECT_NEAR(errors[0].error_m.z(), 0.03, 1e-9);
  const AccuracyFigures f = summarize(errors, {});
  EXPECT_NEAR(f.mae_x_m, 0.01, 1e-9);
  EXPECT_NEAR(f.mae_y_m, 0.0, 1e-9);
  EXPECT_NEAR(f.mae_z_m, 0.03 / 5.0, 1e-9);
  EXPECT_NEAR(f.max_z_m, 0.03, 1e-9);
  const double big = std::hypot(0.01, 0.03);
  const double mean = (0.2 * big + 0.8 * 0.01);
  EXPECT_NEAR(f.mae_ed_m, mean, 1e-9);
  EXPECT_NEAR(f.std_ed_m, std::sqrt(0.2 * big * big + 0.8 * 1e-4 - mean * mean), 1e-9);
  EXPECT_NEAR(f.max_ed_m, big, 1e-9);
  EXPECT_EQ(f.rms_reproj_px, 0.0);  // no residuals given
}

TEST(Evaluation, ReprojectionResidualsAreObservedMinusPredicted) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 20;
  auto samples = sweep(rig, o);
  for (auto& s : samples) {
    s.left_px += Vec2(0.3, -0.4);  // 0.5 px in the left image
  }
  const auto res = reproject_samples(testing::oracle_model(rig), samples);
  ASSERT_TRUE(res[3].valid);
  EXPECT_LT((res[3].left_residual_px - Vec2(0.3, -0.4)).norm(), 1e-9);
  EXPECT_LT(res[3].right_residual_px.norm(), 1e-9);
  EXPECT_LT((res[3].left_predicted_px + Vec2(0.3, -0.4) - samples[3].left_px).norm(), 1e-9);
  // RMS over both images: sqrt((0.25 + 0) / 2).
  EXPECT_NEAR(summarize({}, res).rms_reproj_px, std::sqrt(0.125), 1e-9);
}

TEST(Evaluation, SamplesThatCannotBeTriangulatedAreCountedNotAveraged) {
  const auto rig = make_rig();
  SweepOptions o;
  o.positions = 10;
  auto samples = sweep(rig, o);
  samples[0].left_px.x() = std::nan("");
  const AccuracyFigures f = evaluate(testing::oracle_model(rig), samples);
  EXPECT_EQ(f.failed, 1);
  EXPECT_EQ(f.n, static_cast<long>(samples.size()) - 1);
  EXPECT_LT(f.mae_ed_m, 1e-9);
}

TEST(Evaluation, LinearModelsFromNoisyCalibrationAreCloseToTheOracle) {
  // Without distortion and outliers every method is within a few per cent
  // of the true model triangulating the same noisy pixels.
  const auto rig = make_rig();
  SweepOptions o;
  o.pixel_sigma_px = 0.15;
  const auto calib = sweep(rig, o);
  SweepOptions v = o;
  v.seed = 21;
  v.positions = 500;
  v.theta1_min_rad = -27.8 * testing::kDeg;
  v.theta1_max_rad = 5.6 * testing::kDeg;
  const auto val = sweep(rig, v);
  const double oracle = evaluate(testing::oracle_model(rig), val).mae_ed_m;
  const auto dlt = calibrate_dlt(calib, rig.image);
  const auto sdlt = calibrate_sdlt(calib, rig.image);
  ASSERT_TRUE(dlt.ok() && sdlt.ok());
  const AccuracyFigures fd = evaluate(dlt.model, val), fs = evaluate(sdlt.model, val);
  EXPECT_GT(oracle, 0.001);  // 0.15 px at ~2.5 m is millimetres
  EXPECT_LT(fd.mae_ed_m, 1.05 * oracle);
  EXPECT_LT(fs.mae_ed_m, 1.05 * oracle);
  EXPECT_NEAR(fd.rms_reproj_px, 0.15 * std::sqrt(2.0), 0.02);
}

}  // namespace
}  // namespace tdh::vision
