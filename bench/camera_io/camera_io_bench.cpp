// What the shared-memory ring costs per 640x480 stereo pair: the writer's
// publish (two 300 kB copies under the seqlock) and the reader's copy out
// with the sequence re-check. At 30 fps the budget is 33 ms per frame; the
// ring should cost well under a millisecond of it.
#include "tdh/drivers/camera/shm_ring.hpp"

#include <benchmark/benchmark.h>

#include <unistd.h>

#include <chrono>
#include <string>

namespace {

using namespace tdh::drivers::camera;
using namespace std::chrono_literals;

std::string ring_name(const char* tag) { return "/tdh_bench_" + std::string(tag) + "_" + std::to_string(getpid()); }

StereoFrame make_frame(int w, int h) {
  StereoFrame f;
  f.left = cv::Mat(h, w, CV_8UC1);
  f.right = cv::Mat(h, w, CV_8UC1);
  cv::randu(f.left, 0, 255);
  cv::randu(f.right, 0, 255);
  return f;
}

void BM_ShmWrite640x480(benchmark::State& state) {
  ShmRingWriter w(ring_name("w"), 640, 480, 4);
  if (!w.ok()) {
    state.SkipWithError(w.error().c_str());
    return;
  }
  StereoFrame f = make_frame(640, 480);
  for (auto _ : state) {
    ++f.frame_id;
    benchmark::DoNotOptimize(w.write(f));
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * 2 * 640 * 480);
}
BENCHMARK(BM_ShmWrite640x480)->Unit(benchmark::kMicrosecond);

// One publish followed by one read of it, in the same thread: the full
// transport cost of a pair from the simulator to the service.
void BM_ShmWriteThenRead640x480(benchmark::State& state) {
  const std::string name = ring_name("wr");
  ShmRingWriter w(name, 640, 480, 4);
  ShmSource r(ShmSourceConfig{name, 10000ms});
  if (!w.ok() || !r.open().ok || !r.start().ok) {
    state.SkipWithError("cannot create or open the ring");
    return;
  }
  StereoFrame f = make_frame(640, 480);
  StereoFrame out;
  for (auto _ : state) {
    ++f.frame_id;
    w.write(f);
    if (r.read(out, 0ms) != ReadStatus::ok) {
      state.SkipWithError("read did not return the frame just written");
      return;
    }
    benchmark::DoNotOptimize(out.left.data);
  }
  state.counters["torn_retries"] = static_cast<double>(r.torn_retries());
}
BENCHMARK(BM_ShmWriteThenRead640x480)->Unit(benchmark::kMicrosecond);

// The same with a fresh frame for every read, as every read was before
// ShmSource reused the caller's images: two 300 kB allocations (and their
// page faults) per read on top of the copies. The difference to the figure
// above is what the reuse saves.
void BM_ShmWriteThenReadIntoFreshFrame640x480(benchmark::State& state) {
  const std::string name = ring_name("wf");
  ShmRingWriter w(name, 640, 480, 4);
  ShmSource r(ShmSourceConfig{name, 10000ms});
  if (!w.ok() || !r.open().ok || !r.start().ok) {
    state.SkipWithError("cannot create or open the ring");
    return;
  }
  StereoFrame f = make_frame(640, 480);
  for (auto _ : state) {
    ++f.frame_id;
    w.write(f);
    StereoFrame out;
    if (r.read(out, 0ms) != ReadStatus::ok) {
      state.SkipWithError("read did not return the frame just written");
      return;
    }
    benchmark::DoNotOptimize(out.left.data);
  }
}
BENCHMARK(BM_ShmWriteThenReadIntoFreshFrame640x480)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
