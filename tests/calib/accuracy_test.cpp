// What the calibration must show on generated data (issue 2): every figure is
// the mean Euclidean 3-D error over a validation area of thesis 5.2, for a
// model solved from the in-situ sweep, compared with the oracle (the true
// rig triangulating the same noisy pixels).
#include "tdh/sim/synth.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/evaluation.hpp"
#include "tdh/vision/refine.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace tdh::calib {
namespace {

using sim::SynthRow;
using vision::CalibrationSample;
using vision::StereoModel;

std::vector<CalibrationSample> samples_of(const std::vector<SynthRow>& rows) {
  std::vector<CalibrationSample> out;
  out.reserve(rows.size());
  for (const auto& r : rows) out.push_back({r.p0, r.theta1_rad, r.left_px, r.right_px, r.d2_m});
  return out;
}

enum Model { kDlt, kSdlt, kRefined, kOracle, kModels };
const char* kNames[kModels] = {"DLT", "SDLT", "refined", "oracle"};

struct Outcome {
  std::vector<std::string> areas;
  // mean Euclidean error [area][model], m
  std::vector<std::array<double, kModels>> mae_ed_m;
  // Euclidean error per validation point [area][model][point], m
  std::vector<std::array<std::vector<double>, kModels>> ed_m;

  // Paired comparison over the same validation points: the mean of
  // ed(a) - ed(b) and its standard error. The pairs share the pixel noise,
  // so this resolves much smaller differences than two separate means.
  std::pair<double, double> paired_difference(std::size_t area, Model a, Model b) const {
    const auto& ea = ed_m[area][a];
    const auto& eb = ed_m[area][b];
    const double n = static_cast<double>(ea.size());
    double sum = 0.0, sum2 = 0.0;
    for (std::size_t i = 0; i < ea.size(); ++i) {
      const double d = ea[i] - eb[i];
      sum += d;
      sum2 += d * d;
    }
    const double mean = sum / n;
    const double var = std::max(sum2 / n - mean * mean, 0.0);
    return {mean, std::sqrt(var / (n - 1.0))};
  }
  double worst_ratio_to_oracle(Model m) const {
    double r = 0.0;
    for (const auto& a : mae_ed_m) r = std::max(r, a[m] / a[kOracle]);
    return r;
  }
};

sim::World default_world_from_file() {
  sim::World w = sim::load_world(std::string(TDH_SOURCE_DIR) + "/config/scenarios/default.yaml");
  // The thesis' 4500 calibration points; fewer validation points than the
  // thesis' 3000 keep the binary fast and still put the standard error of
  // each mean below 0.5 % of it.
  w.validation.samples_per_area = 1500;
  w.sweep.holdout_samples = 0;
  return w;
}

Outcome run(const sim::World& w, const std::string& label, vision::RefineOptions ropt = {}) {
  // As the service does: the arm sag is zero at the radial joint's full extension.
  ropt.arm_sag_reference_d2_m = w.robot.geometry.limits.d2_max_m;
  sim::SynthOptions opt;
  opt.seed = w.seed;
  const sim::SynthData data = sim::synthesize(w, opt);
  const auto calib = samples_of(data.calib);
  const auto dlt = vision::calibrate_dlt(calib, w.rig.image);
  const auto sdlt = vision::calibrate_sdlt(calib, w.rig.image);
  const auto refined = vision::refine_stereo(calib, w.rig.image, ropt);
  EXPECT_TRUE(dlt.ok()) << dlt.reason;
  EXPECT_TRUE(sdlt.ok()) << sdlt.reason;
  EXPECT_TRUE(refined.ok()) << refined.reason;
  if (refined.model.arm_sag) {
    const auto& lim = w.robot.geometry.limits;
    const double true_per_m = w.noise.arm_sag ? w.robot.arm_error.size_m / (lim.d2_max_m - lim.d2_min_m) : 0.0;
    std::printf("\n%s: arm sag estimated %.3f mm/m of retraction (true %.3f mm/m)", label.c_str(),
                refined.model.arm_sag->drop_per_m * 1000.0, true_per_m * 1000.0);
  }
  StereoModel oracle;
  oracle.method = vision::ModelMethod::refined;
  oracle.image = w.rig.image;
  oracle.left = w.rig.left;
  oracle.right = w.rig.right;
  const StereoModel* models[kModels] = {&dlt.model, &sdlt.model, &refined.model, &oracle};

  Outcome out;
  std::printf("\n%s: mean Euclidean error (mm), %zu calibration rows\n  %-6s", label.c_str(), calib.size(), "area");
  for (const char* n : kNames) std::printf(" %9s", n);
  std::printf("\n");
  for (const auto& area : data.validation) {
    const auto val = samples_of(area.rows);
    std::array<double, kModels> row{};
    std::array<std::vector<double>, kModels> eds;
    std::printf("  %-6s", area.name.c_str());
    for (int m = 0; m < kModels; ++m) {
      const vision::AccuracyFigures f = vision::evaluate(*models[m], val);
      EXPECT_EQ(f.n, static_cast<long>(val.size())) << kNames[m] << " failed to triangulate some points";
      row[m] = f.mae_ed_m;
      for (const auto& e : vision::triangulate_samples(*models[m], val)) eds[m].push_back(e.ed_m);
      std::printf(" %9.4f", f.mae_ed_m * 1000.0);
    }
    std::printf("\n");
    out.areas.push_back(area.name);
    out.mae_ed_m.push_back(row);
    out.ed_m.push_back(std::move(eds));
  }
  for (int m = 0; m < kOracle; ++m) {
    std::printf("  %s: worst area at %.1f %% of the oracle's error\n", kNames[m],
                100.0 * out.worst_ratio_to_oracle(static_cast<Model>(m)));
  }
  return out;
}

TEST(CalibrationAccuracy, WithoutArmErrorAndOutliersEveryMethodIsWithinFivePercentOfTheOracle) {
  sim::World w = default_world_from_file();
  w.noise.arm_sag = false;
  w.noise.outlier_fraction = 0.0;
  const Outcome o = run(w, "no arm sag, no outliers");
  ASSERT_EQ(o.areas.size(), 3u);
  for (std::size_t a = 0; a < o.areas.size(); ++a) {
    for (int m : {kDlt, kSdlt, kRefined}) {
      EXPECT_LE(o.mae_ed_m[a][m], 1.05 * o.mae_ed_m[a][kOracle]) << kNames[m] << " in " << o.areas[a];
    }
  }
}

// Under the default noise the arm sag (a bias of up to 10 mm in the encoder
// positions, thesis 6.1.5) is in every linear model fitted to those positions
// (about 240 % of the oracle's error); the refined model estimates it with the
// cameras. Refined must be better than each linear model in every area, by
// more than three standard errors of the paired difference (the pairs share
// the pixel noise), and close to the oracle.
void expect_refined_beats_linear_models(const Outcome& o) {
  for (std::size_t a = 0; a < o.areas.size(); ++a) {
    for (Model lin : {kDlt, kSdlt}) {
      const auto [diff, se] = o.paired_difference(a, kRefined, lin);
      std::printf("  %s: refined - %s = %+.4f mm (standard error %.4f mm)\n", o.areas[a].c_str(), kNames[lin],
                  diff * 1000.0, se * 1000.0);
      EXPECT_LT(diff, -3.0 * se) << "refined not better than " << kNames[lin] << " in " << o.areas[a];
    }
    EXPECT_LE(o.mae_ed_m[a][kRefined], 1.05 * o.mae_ed_m[a][kOracle]) << o.areas[a];
  }
}

TEST(CalibrationAccuracy, WithDefaultNoiseRefinedBeatsDltAndSdltInEveryArea) {
  expect_refined_beats_linear_models(run(default_world_from_file(), "default noise"));
}

sim::World with_edge_distortion(sim::World w, double edge_px) {
  for (auto* cam : {&w.rig_spec.left, &w.rig_spec.right}) cam->dist = {0.0, 0.0};
  w.rig = sim::build_rig(w.rig_spec);
  w.rig_spec.left.dist.k1 = sim::k1_for_corner_distortion(w.rig.left, w.rig.image, edge_px);
  w.rig_spec.right.dist.k1 = sim::k1_for_corner_distortion(w.rig.right, w.rig.image, edge_px);
  w.rig = sim::build_rig(w.rig_spec);
  return w;
}

TEST(CalibrationAccuracy, EdgeDistortionOfThreePixelsMovesTheImageCornersByThreePixels) {
  const sim::World w = with_edge_distortion(default_world_from_file(), 3.0);
  for (const auto* cam : {&w.rig.left, &w.rig.right}) {
    double worst = 0.0;
    for (double x : {-0.5, 639.5}) {
      for (double y : {-0.5, 479.5}) {
        const vision::Vec2 ideal(x, y);
        worst = std::max(worst, (vision::distort_pixel(*cam, ideal) - ideal).norm());
      }
    }
    EXPECT_NEAR(worst, 3.0, 0.01);
  }
}

// The distortion's effect is small next to the arm sag (most validation
// pixels lie in the image centre, as thesis 5.2.5 observes), so it is
// measured alone: the arm error off in the world and its estimate off in the
// refined model (estimating a sag that is not there costs 0.012 mm here, as
// much as this test's margin). The linear models then
// lose accuracy the refined model does not.
TEST(CalibrationAccuracy, WithThreePixelEdgeDistortionRefinedIsClearlyBetter) {
  sim::World w = with_edge_distortion(default_world_from_file(), 3.0);
  w.noise.arm_sag = false;
  vision::RefineOptions no_sag;
  no_sag.estimate_arm_sag = false;
  const Outcome o = run(w, "3 px edge distortion, no arm sag, no sag estimate", no_sag);
  for (std::size_t a = 0; a < o.areas.size(); ++a) {
    const double oracle = o.mae_ed_m[a][kOracle];
    const double refined_excess = o.mae_ed_m[a][kRefined] - oracle;
    for (Model lin : {kDlt, kSdlt}) {
      // Clearly: at least 3 % less error than each linear model, and less
      // than a fifth of its excess over the oracle.
      EXPECT_LE(o.mae_ed_m[a][kRefined], 0.97 * o.mae_ed_m[a][lin]) << kNames[lin] << " in " << o.areas[a];
      EXPECT_LT(refined_excess, 0.2 * (o.mae_ed_m[a][lin] - oracle)) << kNames[lin] << " in " << o.areas[a];
    }
  }
}

TEST(CalibrationAccuracy, WithThreePixelEdgeDistortionAndDefaultNoiseRefinedBeatsDltAndSdlt) {
  expect_refined_beats_linear_models(
      run(with_edge_distortion(default_world_from_file(), 3.0), "3 px edge distortion, default noise"));
}

TEST(CalibrationAccuracy, WithThreePercentWrongDetectionsRefinedStaysWithinTwentyPercentOfTheOracle) {
  sim::World w = default_world_from_file();
  w.noise.outlier_fraction = 0.03;
  w.noise.outlier_min_px = 5.0;
  w.noise.outlier_max_px = 25.0;
  // With the arm sag of the default noise: the refined model estimates it
  // while the robust loss discards the wrong detections.
  const Outcome o = run(w, "3 % wrong detections of 5-25 px, default noise");
  for (std::size_t a = 0; a < o.areas.size(); ++a) {
    EXPECT_LE(o.mae_ed_m[a][kRefined], 1.2 * o.mae_ed_m[a][kOracle]) << o.areas[a];
    // The linear least squares have no defence: they fall measurably behind.
    EXPECT_GT(o.mae_ed_m[a][kDlt], o.mae_ed_m[a][kRefined]) << o.areas[a];
    EXPECT_GT(o.mae_ed_m[a][kSdlt], o.mae_ed_m[a][kRefined]) << o.areas[a];
  }
}

}  // namespace
}  // namespace tdh::calib

