// Prints the knock cue's figures (docs/detection/knock_cue.md): for each
// scenario, over many random poses of the well-centre area, the per-frame
// residual of the unknocked rig and of each knock (0.3, 0.5, 1 and 2 deg
// about each axis of either camera), the share of frames with a verdict,
// and the frames that would vote "knocked" on the unknocked rig.
//   knock_figures [--unknocked] [poses] [scenario...]
// (default: 20 poses; default, field/stains_paint, field/grating, field/night;
// --unknocked: the unknocked row only, to survey many poses or scenarios).
#include "knock_fixture.hpp"

#include "tdh/vision/epipolar_monitor.hpp"
#include "tdh/vision/stereo_consistency.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

using namespace tdh;
using namespace tdh::vision;
using namespace tdh::vision::knock_testing;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Row {
  int frames = 0, verdicts = 0, votes = 0;
  std::vector<double> abs_px, signed_px, matched, slope_px;
};

Row run(const sim::World& truth, const sim::RenderOptions& ro, const StereoConsistencyCheck& check,
        const std::vector<sim::WorldState>& scenes, double vote_px, double& ms) {
  Row r;
  const sim::StereoRenderer renderer(truth, ro, 7);
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const sim::StereoPair p = renderer.render(scenes[i], i + 1);
    const auto t0 = std::chrono::steady_clock::now();
    const StereoConsistency c = check.measure(p.left, p.right);
    ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++r.frames;
    if (std::getenv("KNOCK_FRAMES") && c.has_verdict()) {
      std::printf("frame %zu: theta1 %.3f |d| %.2f signed %+.2f slope %+.2f agreeing %d of %d\n", i,
                  scenes[i].true_joints.theta1_rad, c.median_abs_px, c.median_signed_px, c.field_slope_px, c.agreeing,
                  c.matched);
      for (const ConsistencyMatch& m : c.matches) {
        std::printf("   L (%.0f, %.0f) R (%.2f, %.2f) ncc %.3f d %+.2f%s\n", m.left_px.x(), m.left_px.y(), m.right_px.x(),
                    m.right_px.y(), m.ncc, m.residual_px, m.agrees ? "" : " (disagrees)");
      }
    }
    if (!c.has_verdict()) continue;
    ++r.verdicts;
    r.abs_px.push_back(c.median_abs_px);
    r.signed_px.push_back(c.median_signed_px);
    r.matched.push_back(c.agreeing);
    r.slope_px.push_back(std::abs(c.field_slope_px));
    if (c.median_abs_px > vote_px) ++r.votes;
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  int a = 1;
  const bool unknocked_only = argc > a && std::string(argv[a]) == "--unknocked";
  if (unknocked_only) ++a;
  const int poses = argc > a ? std::atoi(argv[a++]) : 20;
  std::vector<std::string> scenarios;
  for (; a < argc; ++a) scenarios.emplace_back(argv[a]);
  if (scenarios.empty()) scenarios = {"default", "field/stains_paint", "field/grating", "field/night"};
  const double vote_px = EpipolarMonitorConfig{}.degrade_px;
  std::printf("per frame: verdicts/frames, then over the frames with a verdict the median of median |d| and of the signed median (px)\n");
  std::printf("a frame votes 'knocked' when its median |d| > %.1f px (EpipolarMonitorConfig::degrade_px)\n\n", vote_px);
  double ms = 0.0;
  int measured = 0;
  for (const std::string& scen : scenarios) {
    const sim::World w = scen == "default" ? sim::default_world() : sim::load_world(scenario(scen));
    const sim::RenderOptions ro = scen == "default" ? sim::RenderOptions{} : sim::load_render_options(scenario(scen));
    const StereoConsistencyCheck check(calibrated_model(w));
    std::mt19937 rng(2026);
    std::vector<sim::WorldState> scenes;
    for (int i = 0; i < poses; ++i) scenes.push_back(random_scene(w, rng));
    const Row base = run(w, ro, check, scenes, vote_px, ms);
    measured += base.frames;
    std::printf("## %s (%d poses)\n\n", scen.c_str(), poses);
    std::printf("| knock | verdicts | median \\|d\\| px | signed px | \\|slope\\| px | agreeing | votes 'knocked' |\n"
                "|---|---|---|---|---|---|---|\n");
    std::printf("| none | %d/%d | %.2f | %+.2f | %.2f | %.0f | %d of %d verdicts |\n", base.verdicts, base.frames,
                median(base.abs_px), median(base.signed_px), median(base.slope_px), median(base.matched), base.votes,
                base.verdicts);
    if (unknocked_only) {
      std::printf("\n");
      continue;
    }
    const char* axes[] = {"tilt", "pan", "roll"};
    for (int side = 0; side < 2; ++side) {
      for (int axis = 0; axis < 3; ++axis) {
        for (double deg : {0.3, 0.5, 1.0, 2.0}) {
          const Row k = run(knocked(w, side == 1, axis, deg), ro, check, scenes, vote_px, ms);
          measured += k.frames;
          std::printf("| %s %s %.1f deg | %d/%d | %.2f | %+.2f | %.2f | %.0f | %d of %d verdicts |\n", side ? "right" : "left",
                      axes[axis], deg, k.verdicts, k.frames, median(k.abs_px), median(k.signed_px), median(k.slope_px),
                      median(k.matched), k.votes, k.verdicts);
        }
      }
    }
    std::printf("\n");
    std::fflush(stdout);
  }
  std::printf("measure(): %.2f ms per 640x480 pair on average over %d pairs (this machine, as loaded)\n", ms / measured,
              measured);
  return 0;
}
