// What the loop does per frame once the pipe is located: encoder lookup at
// the capture time, Kalman update + prediction, inverse kinematics, and the
// publish of one whole input snapshot (copy, ~30 encodes, atomic swap) that
// every fieldbus then serves. The detector's own cost is benchmarked with
// the detector. Figures: mean per iteration from Google Benchmark, and the
// p50 / p99 of the frame-to-snapshot step over the run as counters.
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/vision/encoder_history.hpp"
#include "tdh/vision/kalman.hpp"
#include "tdh/vision/kinematics.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

namespace {

namespace names = tdh::plc::names;
using Clock = std::chrono::steady_clock;

void BM_FrameToSnapshot(benchmark::State& state) {
  auto map = tdh::plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  tdh::plc::RegisterImage image(map);
  tdh::plc::Handshake hs;
  tdh::vision::EncoderHistory enc;
  tdh::vision::GrabPointFilter filter;
  const tdh::vision::TdhGeometry geom;
  for (std::uint32_t k = 0; k < 256; ++k)
    enc.push({k * 0.01, {0.001 * k, 0.8, -1.5707963}, k});
  std::vector<double> lat_us;
  lat_us.reserve(1 << 20);
  double t = 1.0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    t += 1.0 / 30.0;
    const double capture = 2.0 + std::fmod(t, 0.4);
    const auto q = enc.at(capture);
    const tdh::vision::Vec2 xy(0.1 * std::sin(t), 1.7 + 0.02 * std::cos(t));
    filter.update(t, xy);
    const auto e = filter.predict(t + 0.02);
    const auto ik = tdh::vision::inverse(geom, e->position_m, -1.5707963);
    hs.on_result(true, capture, t);
    image.update_input([&](tdh::plc::InputUpdate& u) {
      hs.write(u, t);
      u.set_bit(names::status, names::bit_online, true);
      u.set_bit(names::status, names::bit_camera_left_ok, true);
      u.set_bit(names::status, names::bit_camera_right_ok, true);
      u.set_bit(names::status, names::bit_calibrated, true);
      u.set_bit(names::status, names::bit_target_in_reach, ik.ok());
      u.set(names::fault_code, 0);
      u.set(names::grab_x, e->position_m.x());
      u.set(names::grab_y, e->position_m.y());
      u.set(names::grab_z, 0.0);
      u.set(names::axis_x, 0.0);
      u.set(names::axis_y, 0.0);
      u.set(names::axis_z, 1.0);
      u.set(names::setpoint_theta1, ik.joints.theta1_rad);
      u.set(names::setpoint_d2, ik.joints.d2_m);
      u.set(names::setpoint_theta3, ik.joints.theta3_rad);
      u.set(names::detection_quality, 0.9);
      u.set(names::stereo_points, 120);
      u.set(names::axis_fit_rms, 0.001);
      u.set(names::capture_time, capture);
      u.set(names::processing_latency, 0.001);
      u.set(names::calib_phase, 0);
      u.set(names::calib_samples, 0);
      u.set(names::calib_progress, 0);
    });
    benchmark::DoNotOptimize(q);
    lat_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  std::sort(lat_us.begin(), lat_us.end());
  if (!lat_us.empty()) {
    state.counters["p50_us"] = lat_us[lat_us.size() / 2];
    state.counters["p99_us"] = lat_us[static_cast<std::size_t>(0.99 * static_cast<double>(lat_us.size() - 1))];
  }
}
BENCHMARK(BM_FrameToSnapshot);

void BM_EncoderLookup(benchmark::State& state) {
  tdh::vision::EncoderHistory enc;
  for (std::uint32_t k = 0; k < 256; ++k) enc.push({k * 0.01, {0.001 * k, 0.8, -1.5}, k});
  double t = 0.5;
  for (auto _ : state) {
    t = t > 2.5 ? 0.5 : t + 0.0137;
    benchmark::DoNotOptimize(enc.at(t));
  }
}
BENCHMARK(BM_EncoderLookup);

void BM_KalmanUpdatePredict(benchmark::State& state) {
  tdh::vision::GrabPointFilter f;
  double t = 0.0;
  for (auto _ : state) {
    t += 1.0 / 30.0;
    f.update(t, tdh::vision::Vec2(0.1 * std::sin(t), 1.7));
    benchmark::DoNotOptimize(f.predict(t + 0.02));
  }
}
BENCHMARK(BM_KalmanUpdatePredict);

}  // namespace

BENCHMARK_MAIN();
