// The register image keeps each block's latest snapshot in a SnapshotCell
// (a mutex-guarded shared_ptr) instead of std::atomic<std::shared_ptr>, whose
// libstdc++ 12 load() races with a concurrent store under the C++ memory
// model (snapshot_cell.hpp). Both are measured here in one run, so the ratio
// cell / atomic is read off the same machine at the same moment:
//   Load          a reader's copy of the pointer, nobody writing
//   Publish       the writer's cycle of update_input without the encodes:
//                 load, copy the ~60-word input snapshot, swap it in
//   LoadContended a reader's copy while another thread publishes flat out
//                 (the box publishes at the frame rate, 30 Hz: the worst case)
// and RegisterImage::update_input itself (the product's hot path, now on the
// cell) for scale. Read the medians of
//   tdh_bench_plc --benchmark_repetitions=5 --benchmark_enable_random_interleaving=true
// (interleaved, so a change of the machine's load falls on both alike).
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/plc/snapshot_cell.hpp"

#include <benchmark/benchmark.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>

namespace {

using tdh::plc::BlockSnapshot;

std::shared_ptr<const tdh::plc::RegisterMap> product_map() {
  static auto map = tdh::plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return map;
}

struct AtomicCell {
  explicit AtomicCell(std::shared_ptr<const BlockSnapshot> v) : value(std::move(v)) {}
  std::shared_ptr<const BlockSnapshot> load() const { return value.load(std::memory_order_acquire); }
  void store(std::shared_ptr<const BlockSnapshot> v) { value.store(std::move(v), std::memory_order_release); }
  std::atomic<std::shared_ptr<const BlockSnapshot>> value;
};
using MutexCell = tdh::plc::SnapshotCell<const BlockSnapshot>;

// libstdc++ counts shared_ptr references with plain increments while the
// process has only one thread; the box never has one, so neither does this.
const bool multi_threaded = [] {
  std::thread([] {}).join();
  return true;
}();

std::shared_ptr<const BlockSnapshot> input_snapshot() {
  return std::make_shared<const BlockSnapshot>(product_map(), tdh::plc::Block::input);
}

template <class Cell>
void publish_once(Cell& cell) {
  auto copy = std::make_shared<BlockSnapshot>(*cell.load());
  cell.store(std::move(copy));
}

template <class Cell>
void BM_Load(benchmark::State& state) {
  Cell cell(input_snapshot());
  for (auto _ : state) {
    auto s = cell.load();
    benchmark::DoNotOptimize(s);
  }
}

template <class Cell>
void BM_Publish(benchmark::State& state) {
  Cell cell(input_snapshot());
  for (auto _ : state) publish_once(cell);
}

template <class Cell>
void BM_LoadContended(benchmark::State& state) {
  Cell cell(input_snapshot());
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    while (!stop.load(std::memory_order_relaxed)) publish_once(cell);
  });
  for (auto _ : state) {
    auto s = cell.load();
    benchmark::DoNotOptimize(s);
  }
  stop = true;
  writer.join();
}

void BM_RegisterImageUpdateInput(benchmark::State& state) {
  tdh::plc::RegisterImage image(product_map());
  double x = 0.0;
  for (auto _ : state) {
    x += 1e-4;
    image.update_input([&](tdh::plc::InputUpdate& u) {
      u.set(tdh::plc::names::grab_x, x);
      u.set_bit(tdh::plc::names::status, tdh::plc::names::bit_results_valid, true);
    });
  }
}

void BM_RegisterImageInput(benchmark::State& state) {
  tdh::plc::RegisterImage image(product_map());
  for (auto _ : state) {
    auto s = image.input();
    benchmark::DoNotOptimize(s);
  }
}

BENCHMARK(BM_Load<AtomicCell>)->Name("Load/atomic_shared_ptr");
BENCHMARK(BM_Load<MutexCell>)->Name("Load/snapshot_cell");
BENCHMARK(BM_Publish<AtomicCell>)->Name("Publish/atomic_shared_ptr");
BENCHMARK(BM_Publish<MutexCell>)->Name("Publish/snapshot_cell");
BENCHMARK(BM_LoadContended<AtomicCell>)->Name("LoadContended/atomic_shared_ptr")->UseRealTime();
BENCHMARK(BM_LoadContended<MutexCell>)->Name("LoadContended/snapshot_cell")->UseRealTime();
BENCHMARK(BM_RegisterImageUpdateInput);
BENCHMARK(BM_RegisterImageInput);

}  // namespace

BENCHMARK_MAIN();
