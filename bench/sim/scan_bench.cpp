// CPU time of one soft-PLC scan, excluding the wait for the next deadline and
// the fieldbus round trip: decode the input block (real register map), the
// scan (plant, encoders, supervisor, trip-out program, gate), encode the
// holding block, and push the world state into the renderer's timeline.
// Reported as a fraction of the 10 ms scan period (target: under 5 %).
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/sim/plc/contract_io.hpp"
#include "tdh/sim/plc/scan_clock.hpp"
#include "tdh/sim/plc/soft_plc.hpp"
#include "tdh/sim/world_state.hpp"

#include <benchmark/benchmark.h>
#include <spdlog/spdlog.h>

#include <algorithm>

namespace {

using namespace tdh::sim;
using namespace tdh::sim::plc;
namespace names = tdh::plc::names;

void BM_SimplcScan(benchmark::State& state) {
  spdlog::set_level(spdlog::level::warn);
  const World world = default_world();
  const PlcSpec spec = default_plc_spec(world);
  auto map = tdh::plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  ContractCodec codec(map, world.robot.geometry.limits);
  tdh::plc::RegisterImage image(map);
  double t = 1000.0;
  SoftPlc plc(world, default_pipes(), spec, std::make_unique<TripoutProgram>(world.robot, spec.tripout, 0),
              spec.tripout.ready, 1, t);
  WorldTimeline timeline;
  std::uint32_t counter = 0;
  std::uint64_t scans = 0;
  double cpu_total = 0.0, cpu_max = 0.0;
  for (auto _ : state) {
    // The box's answer: the IK of the true pipe, a new result every third scan.
    const WorldState w = plc.world_state();
    if (scans % 3 == 0) {
      ++counter;
      image.update_input([&](tdh::plc::InputUpdate& u) {
        u.set_bit(names::status, names::bit_online, true);
        u.set(names::result_counter, counter % 65536);
        u.set(names::vision_heartbeat, (counter / 3) % 65536);
        const bool have = !w.pipes.empty() && !w.pipes.front().held;
        u.set_bit(names::status, names::bit_results_valid, have);
        u.set_bit(names::status, names::bit_target_in_reach, have);
        if (have) {
          const auto ik = tdh::vision::inverse(world.robot.geometry, w.pipes.front().grab_point_m.head<2>(),
                                               world.robot.theta3_grab_rad);
          u.set(names::setpoint_theta1, ik.joints.theta1_rad);
          u.set(names::setpoint_d2, ik.joints.d2_m);
          u.set(names::setpoint_theta3, ik.joints.theta3_rad);
        }
      });
    }
    const auto snap = image.input();
    t += spec.scan_period_s;
    // --- the scan's own work, timed on the thread's CPU clock
    const double c0 = thread_cpu_s();
    const VisionInput in = codec.decode_input(snap->words());
    const PlcOutputs out = plc.scan(t, in);
    auto words = codec.encode_holding(out);
    timeline.push(plc.world_state());
    benchmark::DoNotOptimize(words.data());
    const double cpu = thread_cpu_s() - c0;
    state.SetIterationTime(cpu);
    cpu_total += cpu;
    cpu_max = std::max(cpu_max, cpu);
    ++scans;
  }
  state.counters["scans"] = static_cast<double>(scans);
  state.counters["grabs"] = plc.counters().grabs_succeeded;
  const double mean = scans ? cpu_total / static_cast<double>(scans) : 0.0;
  state.counters["cpu_mean_us"] = mean * 1e6;
  state.counters["cpu_max_us"] = cpu_max * 1e6;
  state.counters["pct_of_10ms"] = 100.0 * mean / spec.scan_period_s;
  state.SetLabel("scan CPU time only (decode, scan, encode, timeline)");
}
BENCHMARK(BM_SimplcScan)->Unit(benchmark::kMicrosecond)->UseManualTime()->Iterations(20000);

}  // namespace

BENCHMARK_MAIN();
