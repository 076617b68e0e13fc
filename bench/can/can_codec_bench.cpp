// Encode + decode time per CAN frame of the product map (target < 1 us per
// frame): a tx frame built from the register image's input snapshot, and an
// rx frame decoded and validated, as the bridge does every cycle.
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/names.hpp"

#include <benchmark/benchmark.h>

namespace {

using namespace tdh::plc;

struct Fixture {
  std::shared_ptr<const RegisterMap> regs = load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  std::shared_ptr<const CanMap> can = load_can_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml", regs);
  RegisterImage image{regs};
  Fixture() {
    image.update_input([](InputUpdate& u) {
      u.set(names::grab_x, 1.2345);
      u.set(names::grab_y, -0.5);
      u.set(names::grab_z, 0.25);
      u.set(names::setpoint_theta1, 0.75);
      u.set(names::setpoint_d2, 1.5);
      u.set(names::setpoint_theta3, -0.3);
      u.set(names::result_counter, 7);
    });
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

// One frame: encode from the snapshot, then decode the payload again.
void BM_EncodeDecodeFrame(benchmark::State& state, const char* frame_name) {
  Fixture& fx = fixture();
  const CanFrameDef& f = *fx.can->find(frame_name);
  const auto snap = fx.image.input();
  for (auto _ : state) {
    CanPayload p = encode_frame(f, *snap);
    benchmark::DoNotOptimize(p);
    DecodedFrame d = decode_frame(f, p);
    benchmark::DoNotOptimize(d);
  }
  state.SetLabel(std::to_string(f.signals.size()) + " signals");
}
BENCHMARK_CAPTURE(BM_EncodeDecodeFrame, vision_result_grab, "vision_result_grab");
BENCHMARK_CAPTURE(BM_EncodeDecodeFrame, vision_status_motorola, "vision_status");

// Every tx frame of the map once per iteration, as one publisher cycle.
void BM_EncodeAllTxFrames(benchmark::State& state) {
  Fixture& fx = fixture();
  const auto snap = fx.image.input();
  std::int64_t frames = 0;
  for (auto _ : state) {
    for (const CanFrameDef& f : fx.can->frames()) {
      if (f.direction != CanDirection::tx) continue;
      CanPayload p = encode_frame(f, *snap);
      benchmark::DoNotOptimize(p);
      ++frames;
    }
  }
  state.SetItemsProcessed(frames);
}
BENCHMARK(BM_EncodeAllTxFrames);

// The receiver's work for one encoder frame: decode, validate, atomic write
// of four entries into the holding block (copy + swap of the snapshot).
void BM_ReceiveEncoderFrame(benchmark::State& state) {
  Fixture& fx = fixture();
  const CanFrameDef& f = *fx.can->find("plc_encoder");
  CanPayload p{8, {0x88, 0x13, 0xA0, 0x0F, 0x3C, 0xF6, 0x09, 0x00}};
  for (auto _ : state) {
    WriteResult w = write_frame(f, p, fx.image, 1);
    benchmark::DoNotOptimize(w);
  }
}
BENCHMARK(BM_ReceiveEncoderFrame);

}  // namespace

BENCHMARK_MAIN();
