// Thesis 6.1.6 on the default world: the pinhole models (DLT, SDLT, refined)
// against the weak-perspective (affine) model, solved from the same in-situ
// sweep and compared over the same validation points of every area.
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

using vision::CalibrationSample;

std::vector<CalibrationSample> samples_of(const std::vector<sim::SynthRow>& rows) {
  std::vector<CalibrationSample> out;
  out.reserve(rows.size());
  for (const auto& r : rows) out.push_back({r.p0, r.theta1_rad, r.left_px, r.right_px, r.d2_m});
  return out;
}

TEST(AffineAccuracy, OnTheDefaultWorldEveryPinholeModelBeatsTheWeakPerspectiveInEveryArea) {
  sim::World w = sim::load_world(std::string(TDH_SOURCE_DIR) + "/config/scenarios/default.yaml");
  w.validation.samples_per_area = 1000;
  w.sweep.holdout_samples = 0;
  sim::SynthOptions opt;
  opt.seed = w.seed;
  const sim::SynthData data = sim::synthesize(w, opt);
  const auto calib = samples_of(data.calib);
  vision::RefineOptions ropt;
  ropt.arm_sag_reference_d2_m = w.robot.geometry.limits.d2_max_m;
  const auto affine = vision::calibrate_affine(calib, w.rig.image);
  const auto dlt = vision::calibrate_dlt(calib, w.rig.image);
  const auto sdlt = vision::calibrate_sdlt(calib, w.rig.image);
  const auto refined = vision::refine_stereo(calib, w.rig.image, ropt);
  ASSERT_TRUE(affine.ok()) << affine.reason;
  ASSERT_TRUE(dlt.ok() && sdlt.ok() && refined.ok());
  ASSERT_EQ(data.validation.size(), 3u);
  const std::pair<const char*, const vision::StereoModel*> pinhole[] = {
      {"DLT", &dlt.model}, {"SDLT", &sdlt.model}, {"refined", &refined.model}};
  for (const auto& area : data.validation) {
    const auto val = samples_of(area.rows);
    const auto ea = vision::triangulate_samples(affine.model, val);
    const double mae_affine = vision::summarize(ea, {}).mae_ed_m;
    for (const auto& [name, model] : pinhole) {
      const auto ep = vision::triangulate_samples(*model, val);
      // Paired over the same points (they share the pixel noise): the mean
      // of ed(pinhole) - ed(affine) must be below zero by three standard errors.
      double sum = 0.0, sum2 = 0.0;
      for (std::size_t i = 0; i < val.size(); ++i) {
        ASSERT_TRUE(ea[i].ok() && ep[i].ok());
        const double d = ep[i].ed_m - ea[i].ed_m;
        sum += d;
        sum2 += d * d;
      }
      const double n = static_cast<double>(val.size());
      const double mean = sum / n, se = std::sqrt(std::max(sum2 / n - mean * mean, 0.0) / (n - 1.0));
      const double mae = vision::summarize(ep, {}).mae_ed_m;
      std::printf("  %s: %s %.3f mm, affine %.3f mm, ratio %.0f %% (thesis 6.1.6: 57 %%)\n", area.name.c_str(), name,
                  mae * 1e3, mae_affine * 1e3, 100.0 * mae / mae_affine);
      EXPECT_LT(mean, -3.0 * se) << name << " not better than the affine model in " << area.name;
      EXPECT_LT(mae, mae_affine) << name << " in " << area.name;
    }
  }
}

}  // namespace
}  // namespace tdh::calib
