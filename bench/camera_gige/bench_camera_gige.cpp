// The GigE Vision receive path at 640x480 and 1280x960, 30 Hz software
// trigger: two fake cameras (sim_plc/feed GigeFakeCamera) run in a child
// process, the driver (drivers/camera GigeSource) in this one, both in a
// network namespace the benchmark makes first (tests/support).
//
// Figures per size, over `seconds` of pairs:
//   latency_p50_ms / latency_p99_ms  capture (the camera's stamp, CLOCK_MONOTONIC)
//                                    to read() returning the pair
//   skew_p50_ms / skew_p99_ms        |right stamp - left stamp| of the pairs
//   cpu_pct                          this process' CPU (Aravis' GVCP and GVSP
//                                    threads, the triggers, the copy and the
//                                    pairing) in percent of one core
//   pairs, dropped                   pairs read; images dropped (skew, incomplete)
#include "private_network.hpp"
#include "tdh/drivers/camera/gige_source.hpp"
#include "tdh/sim/feed/gige_camera.hpp"

#include <benchmark/benchmark.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <ctime>
#include <thread>
#include <vector>

namespace {

using namespace tdh::drivers::camera;
using namespace std::chrono_literals;

double cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size() - 1) + 0.5))];
}

// The two cameras, in a child process (this program again, with
// --serve-cameras) so that their CPU is not counted here.
int serve_cameras(int width, int height) {
  auto fill = [](const tdh::sim::feed::FakeImageRequest& r, std::uint8_t* px) {
    std::memset(px, 90, static_cast<size_t>(r.width) * r.height);
    return r.now_ns;
  };
  tdh::sim::feed::GigeFakeCamera left("127.0.0.1", "BENCH-L", width, height, fill);
  tdh::sim::feed::GigeFakeCamera right("127.0.0.2", "BENCH-R", width, height, fill);
  if (!left.running() || !right.running()) return 1;
  pause();  // until the parent's SIGTERM
  return 0;
}

pid_t start_cameras(int width, int height) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  const std::string w = std::to_string(width), h = std::to_string(height);
  execl("/proc/self/exe", "bench_camera_gige", "--serve-cameras", w.c_str(), h.c_str(), static_cast<char*>(nullptr));
  _exit(127);
}

void BM_GigeReceive(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0));
  const int height = static_cast<int>(state.range(1));
  const double seconds = 10.0;
  const pid_t cams = start_cameras(width, height);
  std::this_thread::sleep_for(300ms);
  GigeSourceConfig cfg;
  cfg.left = {"127.0.0.1", "BENCH-L"};
  cfg.right = {"127.0.0.2", "BENCH-R"};
  cfg.width = width;
  cfg.height = height;
  cfg.packet_size = 9000;  // jumbo frames, as a camera network should have
  cfg.trigger_rate_hz = 30.0;
  cfg.max_skew = 10ms;
  std::vector<double> latency_ms, skew_ms;
  GigeStats stats;
  double cpu_pct = NAN;
  for (auto _ : state) {
    GigeSource src(cfg);
    const SourceStatus st = src.open();
    if (!st.ok) {
      state.SkipWithError(st.error.c_str());
      break;
    }
    src.start();
    StereoFrame f;
    // Warm-up: the first pairs carry the stream's start.
    for (int i = 0; i < 10; ++i) (void)src.read(f, 500ms);
    const double c0 = cpu_s();
    const std::int64_t t0 = monotonic_ns();
    while (monotonic_ns() - t0 < static_cast<std::int64_t>(seconds * 1e9)) {
      if (src.read(f, 500ms) != ReadStatus::ok || !(f.left_ok && f.right_ok)) continue;
      latency_ms.push_back(static_cast<double>(monotonic_ns() - f.capture_ns) * 1e-6);
      skew_ms.push_back(std::abs(static_cast<double>(static_cast<std::int64_t>(f.cameras->right.timestamp_ns -
                                                                                f.cameras->left.timestamp_ns))) *
                        1e-6);
    }
    cpu_pct = 100.0 * (cpu_s() - c0) / (static_cast<double>(monotonic_ns() - t0) * 1e-9);
    stats = src.stats();
    src.stop();
  }
  kill(cams, SIGTERM);
  waitpid(cams, nullptr, 0);
  state.counters["latency_p50_ms"] = percentile(latency_ms, 0.50);
  state.counters["latency_p99_ms"] = percentile(latency_ms, 0.99);
  state.counters["skew_p50_ms"] = percentile(skew_ms, 0.50);
  state.counters["skew_p99_ms"] = percentile(skew_ms, 0.99);
  state.counters["cpu_pct"] = cpu_pct;
  state.counters["pairs"] = static_cast<double>(latency_ms.size());
  state.counters["dropped"] =
      static_cast<double>(stats.skew_dropped + stats.left.incomplete + stats.right.incomplete);
}
BENCHMARK(BM_GigeReceive)->Args({640, 480})->Args({1280, 960})->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  signal(SIGTERM, [](int) { _exit(0); });
  if (argc == 4 && std::strcmp(argv[1], "--serve-cameras") == 0) return serve_cameras(std::atoi(argv[2]), std::atoi(argv[3]));
  signal(SIGTERM, SIG_DFL);
  std::string why;
  if (!tdh::testing::enter_private_network(why)) {
    std::fprintf(stderr, "bench_camera_gige: needs a network namespace of its own and cannot make one: %s\n",
                 why.c_str());
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
