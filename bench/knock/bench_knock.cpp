// The knock cue is meant to run on one pair every ~0.25 s beside detection
// at 30 Hz (thesis 4.2.2): its cost per pair at today's 640x480 and at
// 1280x960, on a scene with texture (the stained, painted deck) and on the
// default world's sky (where most corners find no clear match and so cost
// the most searches before they are dropped).
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/vision/stereo_consistency.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <string>

namespace {

using namespace tdh;

sim::World scaled(sim::World w, int factor) {
  if (factor == 1) return w;
  w.rig_spec.image = {640 * factor, 480 * factor};
  for (sim::CameraSpec* c : {&w.rig_spec.left, &w.rig_spec.right}) {
    c->focal_px *= factor;
    c->principal_px = factor * c->principal_px + vision::Vec2(0.5, 0.5) * (factor - 1);
  }
  w.rig = sim::build_rig(w.rig_spec);
  return w;
}

sim::WorldState scene() {
  sim::WorldState s;
  s.true_joints.theta1_rad = -0.1;
  sim::PipeState p;
  p.segment.axis_dir = vision::Vec3(0.01, 0.0, 1.0).normalized();
  p.segment.length_m = 8.0;
  p.segment.bottom_m = vision::Vec3(0.05, 1.75, 0.0) - 3.0 * p.segment.axis_dir;
  p.grab_point_m = vision::Vec3(0.05, 1.75, 0.0);
  s.pipes.push_back(p);
  s.racked = sim::default_pipes().clutter.racked;
  for (const sim::ClutterPipe& c : sim::default_racked_pipes()) s.racked.push_back(c);
  return s;
}

void BM_StereoConsistency(benchmark::State& st, const std::string& scenario, int factor) {
  const std::string file = std::string(TDH_SOURCE_DIR) + "/config/scenarios/" + scenario + ".yaml";
  const bool def = scenario == "default";
  const sim::World w = scaled(def ? sim::default_world() : sim::load_world(file), factor);
  const sim::StereoRenderer r(w, def ? sim::RenderOptions{} : sim::load_render_options(file), 7);
  const sim::StereoPair p = r.render(scene(), 1);
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  const vision::StereoConsistencyCheck check(m);
  const vision::StereoConsistency first = check.measure(p.left, p.right);
  for (auto _ : st) {
    const vision::StereoConsistency c = check.measure(p.left, p.right);
    benchmark::DoNotOptimize(c.median_abs_px);
  }
  st.counters["corners"] = first.corners;
  st.counters["matched"] = first.matched;
  st.counters["verdict"] = first.has_verdict() ? 1.0 : 0.0;
}

BENCHMARK_CAPTURE(BM_StereoConsistency, stains_paint_640x480, std::string("field/stains_paint"), 1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_StereoConsistency, default_640x480, std::string("default"), 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_StereoConsistency, stains_paint_1280x960, std::string("field/stains_paint"), 2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_StereoConsistency, default_1280x960, std::string("default"), 2)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
