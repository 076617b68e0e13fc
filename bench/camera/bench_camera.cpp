// Camera pipeline figures, one thread, 640x480 pairs of the default world:
//   - LED detection and matching per pair (< 0.3 ms);
//   - pipe detection plus the 3-D line and grab point per pair (< 0.5 ms);
//   - the same on every field scenario (config/scenarios/field/*.yaml,
//     BM_PipeDetectionField/NAME; < 0.8 ms on the worst);
//   - the same on a 1280x960 pair of the default world (< 2 ms);
//   - rendering a pair (< 5 ms, so the simulator keeps 30 Hz).
// Beside each detection figure: floor_us, the time to merely read both
// images once (the memory-bandwidth floor, measured in the same run on the
// same images), and x_floor, the detection time as a multiple of it (both in
// this thread's CPU time, so that other load on the machine cancels out).
//
// The pipe figures cycle through kFrames pairs of one scene that differ as a
// camera's consecutive frames do (sensor noise, and the scenario's exposure
// drift, rain and the like): what the box meets on every new frame. One pair
// detected over and over reads about 20 % faster, because the processor's
// branch predictor learns that one image's runs and bands by heart
// (BM_PipeDetectionOnePairRepeated shows it); that figure is not a target.
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/vision/detect_leds.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <ctime>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace {

using namespace tdh;

const sim::World& world() {
  static const sim::World w = sim::default_world();
  return w;
}

// Clutter of the default world: the scenario's stands racked beside the
// workspace and the renderer's fingerboard racks behind it.
std::vector<sim::ClutterPipe> clutter() {
  std::vector<sim::ClutterPipe> c = sim::default_pipes().clutter.racked;
  for (const sim::ClutterPipe& p : sim::default_racked_pipes()) c.push_back(p);
  return c;
}

sim::WorldState led_state() {
  const sim::World& w = world();
  sim::WorldState s;
  s.true_joints = {0.0, 0.85, -1.5708};
  s.true_gripper_p0 = sim::true_gripper_point(w.robot, s.true_joints);
  s.led_tool_mounted = true;
  s.leds_on = true;
  s.true_led_points_m = sim::true_led_points(w.robot, w.tool, s.true_joints);
  s.racked = clutter();
  return s;
}

sim::WorldState pipe_state() {
  sim::WorldState s;
  sim::PipeState p;
  p.segment.axis_dir = vision::Vec3(0.02, -0.01, 1.0).normalized();
  p.segment.bottom_m = vision::Vec3(0.1, 1.75, 0.0) - 3.0 * p.segment.axis_dir;
  s.pipes.push_back(p);
  s.racked = clutter();
  return s;
}

vision::StereoModel true_model() {
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = world().rig.image;
  m.left = world().rig.left;
  m.right = world().rig.right;
  return m;
}

const sim::StereoPair& led_pair() {
  static const sim::StereoPair p = sim::StereoRenderer(world()).render(led_state(), 1);
  return p;
}
const sim::StereoPair& pipe_pair() {
  static const sim::StereoPair p = sim::StereoRenderer(world()).render(pipe_state(), 1);
  return p;
}

// Consecutive frames of one scene: frame ids 1 .. kFrames.
constexpr int kFrames = 8;
std::vector<sim::StereoPair> frames(const sim::StereoRenderer& r, const sim::WorldState& s) {
  std::vector<sim::StereoPair> out;
  for (int i = 1; i <= kFrames; ++i) out.push_back(r.render(s, static_cast<std::uint64_t>(i)));
  return out;
}
const std::vector<sim::StereoPair>& pipe_frames() {
  static const std::vector<sim::StereoPair> f = frames(sim::StereoRenderer(world()), pipe_state());
  return f;
}

// How many of the frames give a pipe, and the first reason of one that does not.
int found_in(const vision::PipeLocator& loc, const std::vector<sim::StereoPair>& f, std::string* why = nullptr) {
  int n = 0;
  for (const sim::StereoPair& p : f) {
    const vision::PipeResult r = loc.locate(p.left, p.right, 0.0, 0.0);
    n += r.found() ? 1 : 0;
    if (!r.found() && why && why->empty()) *why = r.reason;
  }
  return n;
}

// Every byte of both images summed, 8 at a time: reading a pair once.
std::uint64_t read_once(const sim::StereoPair& p) {
  std::uint64_t acc = 0;
  for (const cv::Mat* m : {&p.left, &p.right}) {
    const std::size_t n = m->total() / 8;
    for (std::size_t i = 0; i < n; ++i) {
      std::uint64_t w;
      std::memcpy(&w, m->data + 8 * i, 8);
      acc += w;
    }
  }
  return acc;
}

// This thread's CPU time: the machine running the benchmarks is shared, and
// wall time then counts other processes' slices too.
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double floor_seconds(const sim::StereoPair& p) {
  const int reps = 3000;
  std::uint64_t sink = 0;
  const double t0 = thread_cpu_s();
  for (int i = 0; i < reps; ++i) {
    sink += read_once(p);
    benchmark::DoNotOptimize(sink);
    benchmark::ClobberMemory();
  }
  return (thread_cpu_s() - t0) / reps;
}

// floor_us and x_floor (CPU time per iteration over the floor's CPU time).
template <typename F>
void run_against_floor(benchmark::State& st, const sim::StereoPair& p, F&& body) {
  const double t0 = thread_cpu_s();
  for (auto _ : st) body();
  const double per_iter = (thread_cpu_s() - t0) / static_cast<double>(st.iterations());
  const double floor = floor_seconds(p);
  st.counters["floor_us"] = floor * 1e6;
  st.counters["x_floor"] = per_iter / floor;
}

void BM_ReadPairOnce(benchmark::State& st) {
  const sim::StereoPair& p = pipe_pair();
  for (auto _ : st) benchmark::DoNotOptimize(read_once(p));
  st.SetBytesProcessed(static_cast<std::int64_t>(st.iterations()) * 2 * 640 * 480);
}
BENCHMARK(BM_ReadPairOnce)->Unit(benchmark::kMicrosecond);

void BM_LedDetectionPerPair(benchmark::State& st) {
  const sim::StereoPair& p = led_pair();
  vision::LedScratch sl, sr;
  const vision::LedDetectorConfig cfg;
  {
    const vision::LedMatch m = vision::match_leds(vision::detect_leds(p.left, cfg, sl), vision::detect_leds(p.right, cfg, sr));
    if (!m.ok() || m.pairs.size() != 4) {
      st.SkipWithError("the LED pair does not give 4 matched LEDs");
      return;
    }
  }
  run_against_floor(st, p, [&] {
    const vision::LedMatch m = vision::match_leds(vision::detect_leds(p.left, cfg, sl), vision::detect_leds(p.right, cfg, sr));
    benchmark::DoNotOptimize(m.pairs.data());
  });
}
BENCHMARK(BM_LedDetectionPerPair)->Unit(benchmark::kMicrosecond);

// One pass over the frames, one pair per iteration, in order.
template <typename F>
void run_frames(benchmark::State& st, const std::vector<sim::StereoPair>& f, F&& body) {
  std::size_t k = 0;
  run_against_floor(st, f.front(), [&] {
    body(f[k]);
    k = k + 1 == f.size() ? 0 : k + 1;
  });
}

void BM_PipeDetectionAnd3dLinePerPair(benchmark::State& st) {
  const std::vector<sim::StereoPair>& f = pipe_frames();
  const vision::PipeLocator loc(true_model());
  std::string why;
  if (found_in(loc, f, &why) != kFrames) {
    st.SkipWithError(("pipe not found: " + why).c_str());
    return;
  }
  run_frames(st, f, [&](const sim::StereoPair& p) {
    const vision::PipeResult r = loc.locate(p.left, p.right, 0.0, 0.0);
    benchmark::DoNotOptimize(r.grab_point_m.data());
  });
}
BENCHMARK(BM_PipeDetectionAnd3dLinePerPair)->Unit(benchmark::kMicrosecond);

// The same detection on the first of those frames only, over and over: the
// branch predictor's best case, for comparison (not a target).
void BM_PipeDetectionOnePairRepeated(benchmark::State& st) {
  const sim::StereoPair& p = pipe_pair();
  const vision::PipeLocator loc(true_model());
  run_against_floor(st, p, [&] {
    const vision::PipeResult r = loc.locate(p.left, p.right, 0.0, 0.0);
    benchmark::DoNotOptimize(r.grab_point_m.data());
  });
}
BENCHMARK(BM_PipeDetectionOnePairRepeated)->Unit(benchmark::kMicrosecond);

// The band scan of one image alone (the default world's left image), with
// band widths of 15-45 px anywhere: the first stage of every pipe detection,
// and the one that reads every pixel.
void BM_BandScanPerImage(benchmark::State& st) {
  const std::vector<sim::StereoPair>& f = pipe_frames();
  vision::WidthTable widths(world().rig.image, 16);
  std::fill(widths.min_px.begin(), widths.min_px.end(), 15.0f);
  std::fill(widths.max_px.begin(), widths.max_px.end(), 45.0f);
  const vision::BandScanConfig cfg;
  vision::BandScan scan;
  vision::scan_dark_bands(f.front().left, widths, cfg, scan);
  st.counters["points"] = static_cast<double>(scan.points.size());
  std::size_t k = 0;
  for (auto _ : st) {
    vision::scan_dark_bands(f[k].left, widths, cfg, scan);
    k = k + 1 == f.size() ? 0 : k + 1;
    benchmark::DoNotOptimize(scan.points.data());
  }
}
BENCHMARK(BM_BandScanPerImage)->Unit(benchmark::kMicrosecond);

// A pair with clutter only: the cost of saying "no pipe".
void BM_PipeDetectionNoPipePerPair(benchmark::State& st) {
  sim::WorldState s;
  s.racked = clutter();
  const std::vector<sim::StereoPair> f = frames(sim::StereoRenderer(world()), s);
  const vision::PipeLocator loc(true_model());
  st.counters["found"] = found_in(loc, f);  // false pipes: 0 expected
  run_frames(st, f, [&](const sim::StereoPair& p) {
    const vision::PipeResult r = loc.locate(p.left, p.right, 0.0, 0.0);
    benchmark::DoNotOptimize(r.status);
  });
}
BENCHMARK(BM_PipeDetectionNoPipePerPair)->Unit(benchmark::kMicrosecond);

void BM_RenderPipePair(benchmark::State& st) {
  const sim::StereoRenderer r(world());
  const sim::WorldState s = pipe_state();
  sim::StereoPair out;
  std::uint64_t id = 0;
  for (auto _ : st) {
    r.render(s, id++, out);
    benchmark::DoNotOptimize(out.left.data);
  }
}
BENCHMARK(BM_RenderPipePair)->Unit(benchmark::kMicrosecond);

void BM_RenderLedPair(benchmark::State& st) {
  const sim::StereoRenderer r(world());
  const sim::WorldState s = led_state();
  sim::StereoPair out;
  std::uint64_t id = 0;
  for (auto _ : st) {
    r.render(s, id++, out);
    benchmark::DoNotOptimize(out.left.data);
  }
}
BENCHMARK(BM_RenderLedPair)->Unit(benchmark::kMicrosecond);

// A pair of a field scenario (its render section), the pipe of pipe_state.
void BM_PipeDetectionField(benchmark::State& st, const std::string& file) {
  const sim::World w = sim::load_world(file);
  const sim::StereoRenderer r(w, sim::load_render_options(file), w.seed);
  sim::WorldState s = pipe_state();
  s.pipes.front().segment.diameter_m = sim::load_pipes(file).pipe.diameter_m;
  const std::vector<sim::StereoPair> f = frames(r, s);
  vision::PipeLocatorConfig cfg;
  cfg.pipe_diameter_m = s.pipes.front().segment.diameter_m;
  const vision::PipeLocator loc(true_model(), cfg);
  st.counters["found"] = found_in(loc, f);  // of kFrames
  run_frames(st, f, [&](const sim::StereoPair& p) {
    const vision::PipeResult res = loc.locate(p.left, p.right, 0.0, 0.0);
    benchmark::DoNotOptimize(res.grab_point_m.data());
  });
}

// Today's cameras: the default world's rig at 1280x960 (focal length and
// principal point doubled: the same view, four times the pixels).
void BM_PipeDetection1280x960(benchmark::State& st) {
  sim::World w = sim::default_world();
  w.rig_spec.image = {1280, 960};
  for (sim::CameraSpec* c : {&w.rig_spec.left, &w.rig_spec.right}) {
    c->focal_px *= 2.0;
    c->principal_px = 2.0 * c->principal_px + vision::Vec2(0.5, 0.5);
  }
  w.rig = sim::build_rig(w.rig_spec);
  const std::vector<sim::StereoPair> f = frames(sim::StereoRenderer(w), pipe_state());
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  const vision::PipeLocator loc(m);
  std::string why;
  if (found_in(loc, f, &why) != kFrames) {
    st.SkipWithError(("pipe not found: " + why).c_str());
    return;
  }
  run_frames(st, f, [&](const sim::StereoPair& p) {
    const vision::PipeResult r = loc.locate(p.left, p.right, 0.0, 0.0);
    benchmark::DoNotOptimize(r.grab_point_m.data());
  });
}
BENCHMARK(BM_PipeDetection1280x960)->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(std::string(TDH_SOURCE_DIR) + "/config/scenarios/field")) {
    if (e.path().extension() == ".yaml") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  for (const std::string& f : files) {
    benchmark::RegisterBenchmark(("BM_PipeDetectionField/" + std::filesystem::path(f).stem().string()).c_str(),
                                 [f](benchmark::State& st) { BM_PipeDetectionField(st, f); })
        ->Unit(benchmark::kMicrosecond);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
