// Speed targets of issue #2, read off this program's output:
//   accumulate + solve DLT (both cameras) + SDLT over 40,000 samples  < 10 ms
//   the same 40,000 samples: DLT alone against the affine model of thesis
//   6.1.6 (both cameras each), the comparison of "their method is fast"
//   refine a 4,500-sample stereo model                                < 1 s
//   triangulate one point, each method                                < 2 us
#include "calibration_fixture.hpp"
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/refine.hpp"
#include "tdh/vision/triangulation.hpp"

#include <benchmark/benchmark.h>

#include <map>
#include <vector>

namespace {

using namespace tdh::vision;

testing::RigOptions distorted() {
  testing::RigOptions ro;
  ro.k1_left = 0.018;
  ro.k1_right = 0.020;
  return ro;
}

const std::vector<CalibrationSample>& samples_40k() {
  static const auto s = [] {
    testing::SweepOptions o;
    o.positions = 10000;
    o.pixel_sigma_px = 0.15;
    return testing::sweep(testing::make_rig(distorted()), o);
  }();
  return s;
}

const std::vector<CalibrationSample>& samples_4500(double outliers) {
  static std::map<double, std::vector<CalibrationSample>> cache;
  auto it = cache.find(outliers);
  if (it == cache.end()) {
    testing::SweepOptions o;
    o.pixel_sigma_px = 0.15;
    o.outlier_fraction = outliers;
    it = cache.emplace(outliers, testing::sweep(testing::make_rig(distorted()), o)).first;
  }
  return it->second;
}

void BM_AccumulateAndSolveDltAndSdlt40k(benchmark::State& state) {
  const auto& s = samples_40k();
  const ImageSize image;
  for (auto _ : state) {
    StereoCalibrationAccumulator acc;
    for (const auto& x : s) acc.add(x);
    auto dlt = solve_dlt(acc, image);
    auto sdlt = solve_sdlt(acc, image);
    benchmark::DoNotOptimize(dlt.model.H_left(0, 0));
    benchmark::DoNotOptimize(sdlt.model.H(0, 0));
    if (!dlt.ok() || !sdlt.ok()) state.SkipWithError("solve failed");
  }
  state.counters["samples"] = static_cast<double>(s.size());
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * s.size()));
}
BENCHMARK(BM_AccumulateAndSolveDltAndSdlt40k)->Unit(benchmark::kMillisecond);

// One camera pair, the same samples: the 11-parameter DLT against the
// 8-parameter affine camera, each with its own accumulator.
void BM_AccumulateAndSolveDlt40k(benchmark::State& state) {
  const auto& s = samples_40k();
  const ImageSize image;
  for (auto _ : state) {
    DltAccumulator l, r;
    for (const auto& x : s) {
      const Vec3 p1 = torso_point(x);
      l.add(p1, x.left_px);
      r.add(p1, x.right_px);
    }
    auto dlt = solve_dlt(l, r, image);
    benchmark::DoNotOptimize(dlt.model.H_left(0, 0));
    if (!dlt.ok()) state.SkipWithError("solve failed");
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * s.size()));
}
BENCHMARK(BM_AccumulateAndSolveDlt40k)->Unit(benchmark::kMillisecond);

void BM_AccumulateAndSolveAffine40k(benchmark::State& state) {
  const auto& s = samples_40k();
  const ImageSize image;
  for (auto _ : state) {
    AffineAccumulator l, r;
    for (const auto& x : s) {
      const Vec3 p1 = torso_point(x);
      l.add(p1, x.left_px);
      r.add(p1, x.right_px);
    }
    auto affine = solve_affine(l, r, image);
    benchmark::DoNotOptimize(affine.model.H_left(0, 0));
    if (!affine.ok()) state.SkipWithError("solve failed");
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * s.size()));
}
BENCHMARK(BM_AccumulateAndSolveAffine40k)->Unit(benchmark::kMillisecond);

void BM_AccumulateAndSolveDltAndSdlt40kWithCorrection(benchmark::State& state) {
  const auto& s = samples_40k();
  const auto rig = testing::make_rig(distorted());
  const ImageSize image;
  for (auto _ : state) {
    StereoCalibrationAccumulator acc(testing::correction_of(rig.left), testing::correction_of(rig.right));
    for (const auto& x : s) acc.add(x);
    auto dlt = solve_dlt(acc, image);
    auto sdlt = solve_sdlt(acc, image);
    benchmark::DoNotOptimize(dlt.model.H_left(0, 0));
    benchmark::DoNotOptimize(sdlt.model.H(0, 0));
  }
}
BENCHMARK(BM_AccumulateAndSolveDltAndSdlt40kWithCorrection)->Unit(benchmark::kMillisecond);

void BM_RefineStereo4500(benchmark::State& state) {
  const auto& s = samples_4500(static_cast<double>(state.range(0)) / 100.0);
  const ImageSize image;
  RefineResult r;
  for (auto _ : state) {
    r = refine_stereo(s, image);
    benchmark::DoNotOptimize(r.model.left.fx);
  }
  state.counters["outlier_pct"] = static_cast<double>(state.range(0));
  state.counters["rms_px"] = r.model.figures.rms_reproj_px;
  state.counters["inliers"] = static_cast<double>(r.model.figures.inliers);
  state.counters["lm_iters_left"] = r.left.iterations;
}
BENCHMARK(BM_RefineStereo4500)->Arg(0)->Arg(3)->Unit(benchmark::kMillisecond);

struct TriangulationSetup {
  StereoModel dlt, sdlt, refined, affine;
  std::vector<CalibrationSample> points;
};

const TriangulationSetup& triangulation_setup() {
  static const TriangulationSetup t = [] {
    TriangulationSetup t;
    const auto rig = testing::make_rig(distorted());
    const auto& calib = samples_4500(0.0);
    t.dlt = calibrate_dlt(calib, rig.image).model;
    t.sdlt = calibrate_sdlt(calib, rig.image).model;
    t.refined = refine_stereo(calib, rig.image).model;
    t.affine = calibrate_affine(calib, rig.image).model;
    testing::SweepOptions o;
    o.positions = 256;
    o.seed = 5;
    o.pixel_sigma_px = 0.15;
    t.points = testing::sweep(rig, o);
    return t;
  }();
  return t;
}

void triangulate_bench(benchmark::State& state, const StereoModel& m) {
  const auto& pts = triangulation_setup().points;
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& s = pts[i++ % pts.size()];
    auto t = triangulate(m, s.left_px, s.right_px);
    benchmark::DoNotOptimize(t.p1);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()));
}

void BM_TriangulateDlt(benchmark::State& state) { triangulate_bench(state, triangulation_setup().dlt); }
void BM_TriangulateSdlt(benchmark::State& state) { triangulate_bench(state, triangulation_setup().sdlt); }
void BM_TriangulateRefined(benchmark::State& state) { triangulate_bench(state, triangulation_setup().refined); }
void BM_TriangulateAffine(benchmark::State& state) { triangulate_bench(state, triangulation_setup().affine); }
BENCHMARK(BM_TriangulateDlt)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_TriangulateAffine)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_TriangulateSdlt)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_TriangulateRefined)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
