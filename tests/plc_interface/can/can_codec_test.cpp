#include "can_test_support.hpp"
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/names.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace tdh::plc {
namespace {

using test::product_can_map;
using test::signal;

// A single-signal map built on the product registers, to test bit layouts.
std::shared_ptr<const CanMap> one_signal_map(const std::string& sig) {
  const std::string text =
      "can:\n  bitrate: 500000\n  frames:\n    - {name: t, id: 0x300, direction: tx, dlc: 8, period_ms: 10, "
      "signals: [" +
      sig + "]}\n";
  return parse_can_map(text, "test.yaml", test::product_registers());
}

TEST(CanCodec, IntelSignedLittleEndianBytes) {
  const auto& f = *product_can_map()->find("vision_result_grab");
  const CanSignal& x = signal(f, "grab_x");
  std::array<std::uint8_t, 8> d{};
  const EncodedSignal e = encode_signal(x, -1.0);  // -1 m / 0.0005 = -2000 = 0xF830
  ASSERT_EQ(e.status, CodecStatus::ok);
  insert_raw(x, e.raw, d);
  EXPECT_EQ(d[0], 0x30);
  EXPECT_EQ(d[1], 0xF8);
  EXPECT_EQ(d[2], 0x00);
  const DecodedSignal back = decode_signal(x, extract_raw(x, d));
  EXPECT_DOUBLE_EQ(back.value, -1.0);
}

TEST(CanCodec, IntelUnalignedSignal) {
  const auto map = one_signal_map("{name: calib_samples, start_bit: 4, length: 12, range: [0, 4000]}");
  const CanSignal& s = map->frames()[0].signals[0];
  std::array<std::uint8_t, 8> d{};
  d.fill(0xFF);
  insert_raw(s, 0xABC, d);
  // LSB nibble in the high half of byte 0, the rest in byte 1; neighbours untouched.
  EXPECT_EQ(d[0], 0xCF);
  EXPECT_EQ(d[1], 0xAB);
  EXPECT_EQ(d[2], 0xFF);
  EXPECT_EQ(extract_raw(s, d), 0xABCu);
}

TEST(CanCodec, MotorolaBigEndianBytes) {
  const auto& f = *product_can_map()->find("vision_status");
  const CanSignal& seq = signal(f, "cmd_ack_seq");  // MSB at bit 31: bytes 3 and 4
  std::array<std::uint8_t, 8> d{};
  insert_raw(seq, 0x1234, d);
  EXPECT_EQ(d[3], 0x12);
  EXPECT_EQ(d[4], 0x34);
  const CanSignal& state = signal(f, "cmd_state");  // high nibble of byte 6
  const CanSignal& error = signal(f, "cmd_error");  // low nibble of byte 6
  insert_raw(state, 0x3, d);
  insert_raw(error, 0x5, d);
  EXPECT_EQ(d[6], 0x35);
  EXPECT_EQ(extract_raw(seq, d), 0x1234u);
  EXPECT_EQ(extract_raw(state, d), 0x3u);
}

TEST(CanCodec, MotorolaSignalCrossingBytesFromMidByte) {
  const auto map = one_signal_map("{name: calib_samples, start_bit: 3, length: 12, byte_order: motorola, range: [0, 4000]}");
  const CanSignal& s = map->frames()[0].signals[0];
  std::array<std::uint8_t, 8> d{};
  insert_raw(s, 0xABC, d);
  // MSB at byte 0 bit 3: bits 11..8 in byte 0's low nibble, 7..0 in byte 1.
  EXPECT_EQ(d[0], 0x0A);
  EXPECT_EQ(d[1], 0xBC);
  EXPECT_EQ(s.payload_mask, 0xFF0Full);
}

TEST(CanCodec, SignedMotorolaSignExtends) {
  const auto map = one_signal_map("{name: grab_x, start_bit: 7, length: 16, byte_order: motorola, scale: 0.001}");
  const CanSignal& s = map->frames()[0].signals[0];
  std::array<std::uint8_t, 8> d{0xFF, 0x38};  // 0xFF38 = -200
  const DecodedSignal v = decode_signal(s, extract_raw(s, d));
  ASSERT_TRUE(v.valid());
  EXPECT_DOUBLE_EQ(v.value, -0.2);
}

TEST(CanCodec, OffsetIsAppliedBothWays) {
  const auto map = one_signal_map("{name: grab_z, start_bit: 0, length: 8, signed: false, scale: 0.01, offset: -1, range: [-1, 1]}");
  const CanSignal& s = map->frames()[0].signals[0];
  EXPECT_EQ(encode_signal(s, -1.0).raw, 0u);
  EXPECT_EQ(encode_signal(s, 0.5).raw, 150u);
  EXPECT_DOUBLE_EQ(decode_signal(s, 200).value, 1.0);
}

TEST(CanCodec, InvalidAndOutOfRangeValues) {
  const auto& f = *product_can_map()->find("vision_result_grab");
  const CanSignal& x = signal(f, "grab_x");
  EXPECT_EQ(encode_signal(x, std::nan("")).raw, 0x8000u);
  EXPECT_EQ(encode_signal(x, std::nan("")).status, CodecStatus::not_finite);
  EXPECT_EQ(encode_signal(x, 10.5).raw, 0x8000u);
  EXPECT_EQ(encode_signal(x, 10.5).status, CodecStatus::out_of_range);
  EXPECT_EQ(decode_signal(x, 0x8000).status, CodecStatus::invalid_code);
  EXPECT_TRUE(std::isnan(decode_signal(x, 0x8000).value));
  // Raw 25000 = 12.5 m is representable but outside the signal's range.
  EXPECT_EQ(decode_signal(x, 25000).status, CodecStatus::out_of_range);
  // data_age saturates (as in the register map): 100 s -> 65.534 s.
  const CanSignal& age = signal(*product_can_map()->find("vision_heartbeat"), "data_age");
  const EncodedSignal e = encode_signal(age, 100.0);
  EXPECT_EQ(e.status, CodecStatus::saturated);
  EXPECT_EQ(e.raw, 65534u);
}

TEST(CanCodec, CountersWrapToTheSignalLength) {
  const CanSignal& c = signal(*product_can_map()->find("vision_result_axis"), "result_counter");
  EXPECT_EQ(c.length, 8u);
  EXPECT_EQ(encode_signal(c, 300).raw, 44u);
  EXPECT_FALSE(c.invalid_raw.has_value());
}

TEST(CanCodec, EnumsRefuseUndefinedValues) {
  const CanSignal& cmd = signal(*product_can_map()->find("plc_command"), "command");
  EXPECT_EQ(decode_signal(cmd, 1).status, CodecStatus::ok);
  EXPECT_EQ(decode_signal(cmd, 200).status, CodecStatus::not_in_enum);
  EXPECT_EQ(decode_signal(cmd, 255).status, CodecStatus::invalid_code);
}

TEST(CanCodec, EverySignalRoundTripsWithinHalfAStep) {
  std::mt19937 rng(7);
  for (const CanFrameDef& f : product_can_map()->frames()) {
    for (const CanSignal& s : f.signals) {
      if (s.kind != SignalKind::scaled) continue;
      std::uniform_real_distribution<double> u(s.min, s.max);
      for (int i = 0; i < 200; ++i) {
        const double v = u(rng);
        std::array<std::uint8_t, 8> d{};
        const EncodedSignal e = encode_signal(s, v);
        ASSERT_TRUE(e.valid()) << f.name << "." << s.name << " " << v;
        insert_raw(s, e.raw, d);
        const DecodedSignal back = decode_signal(s, extract_raw(s, d));
        ASSERT_TRUE(back.valid()) << f.name << "." << s.name;
        EXPECT_LE(std::abs(back.value - v), s.scale / 2 + 1e-12) << f.name << "." << s.name;
      }
    }
  }
}

TEST(CanCodec, TxFrameCarriesTheRegisterImage) {
  RegisterImage image(test::product_registers());
  image.update_input([](InputUpdate& u) {
    u.set(names::grab_x, 1.2345);
    u.set(names::grab_y, -0.5);
    u.set(names::grab_z, 0.25);
    u.set(names::result_counter, 7);
  });
  const auto& f = *product_can_map()->find("vision_result_grab");
  const CanPayload p = encode_frame(f, *image.input());
  EXPECT_EQ(p.dlc, 8);
  // 1.2345 m -> 2469 (0x09A5) at 0.5 mm, -0.5 -> -1000 (0xFC18), 0.25 -> 500 (0x01F4), counter 7.
  const std::array<std::uint8_t, 8> expect{0xA5, 0x09, 0x18, 0xFC, 0xF4, 0x01, 0x07, 0x00};
  EXPECT_EQ(p.data, expect);
  // Before any result the set-points are invalid: the invalid raw goes out.
  const CanPayload j = encode_frame(*product_can_map()->find("vision_result_joints"), *image.input());
  EXPECT_EQ(j.data[0], 0x00);
  EXPECT_EQ(j.data[1], 0x80);
}

// 0x193: the image quality and the pipe size, from the input registers.
TEST(CanCodec, ImageQualityFrameCarriesContrastExposureAndThePipeSize) {
  RegisterImage image(test::product_registers());
  const auto& f = *product_can_map()->find("vision_image_quality");
  EXPECT_EQ(f.id, 0x193u);
  EXPECT_EQ(f.direction, CanDirection::tx);
  image.update_input([](InputUpdate& u) {
    u.set(names::band_contrast, 37);
    u.set(names::exposure_left, 0);   // OK
    u.set(names::exposure_right, 2);  // OVER
    u.set(names::pipe_diameter_active, 0.0889);
    u.set(names::pipe_diameter_measured, 0.0733);
    u.set(names::result_counter, 9);
  });
  const CanPayload p = encode_frame(f, *image.input());
  EXPECT_EQ(p.dlc, 7);
  // 37 DN; left 0 and right 2 in the two nibbles; 889 (0x0379) and 733 (0x02DD) at 0.1 mm; counter 9.
  const std::array<std::uint8_t, 8> expect{37, 0x20, 0x79, 0x03, 0xDD, 0x02, 9, 0x00};
  EXPECT_EQ(p.data, expect);
  const DecodedFrame d = decode_frame(f, p);
  ASSERT_TRUE(d.dlc_ok);
  EXPECT_NEAR(d.signals[3].value, 0.0889, 1e-9);
}

// 0x194: the models in use; 0x195: during CALIB_REFERENCE, the pose
// recorded last, the answer a PLC on CAN waits for before it moves on.
TEST(CanCodec, ModelAndReferenceFramesCarryTheModelsAndThePoseRecorded) {
  RegisterImage image(test::product_registers());
  const auto& m = *product_can_map()->find("vision_model");
  const auto& r = *product_can_map()->find("vision_reference");
  EXPECT_EQ(m.id, 0x194u);
  EXPECT_EQ(r.id, 0x195u);
  EXPECT_EQ(r.direction, CanDirection::tx);
  image.update_input([](InputUpdate& u) {
    u.set(names::camera_model, 3);  // REFINED
    u.set(names::arm_model, 2);     // SURVEYED
    u.set(names::arm_model_uncertainty, 0.00097);
    u.set(names::reference_accuracy, 0.00086);
    u.set(names::reference_pose_recorded, 5);
  });
  const CanPayload pm = encode_frame(m, *image.input());
  EXPECT_EQ(pm.dlc, 6);
  // 3, 2; 97 and 86 at 0.01 mm.
  const std::array<std::uint8_t, 8> expect_m{3, 2, 97, 0, 86, 0, 0, 0};
  EXPECT_EQ(pm.data, expect_m);
  const CanPayload pr = encode_frame(r, *image.input());
  EXPECT_EQ(pr.dlc, 2);
  EXPECT_EQ(pr.data[0], 5);
  EXPECT_EQ(pr.data[1], 0);
}

TEST(CanCodec, RxFrameWritesTheHoldingBlockThroughItsValidation) {
  RegisterImage image(test::product_registers());
  const auto& f = *product_can_map()->find("plc_encoder");
  // theta1 1.0 rad = 5000 (0x1388), d2 2.0 m = 4000 (0x0FA0), theta3 -0.5 rad = -2500 (0xF63C), counter 9.
  CanPayload p{8, {0x88, 0x13, 0xA0, 0x0F, 0x3C, 0xF6, 0x09, 0x00}};
  const WriteResult w = write_frame(f, p, image, 123);
  ASSERT_TRUE(w.ok()) << to_string(w.status);
  const auto h = image.holding();
  EXPECT_NEAR(h->get(names::encoder_theta1).value, 1.0, 1e-9);
  EXPECT_NEAR(h->get(names::encoder_d2).value, 2.0, 1e-9);
  EXPECT_NEAR(h->get(names::encoder_theta3).value, -0.5, 1e-9);
  EXPECT_EQ(h->get(names::encoder_counter).code, 9u);
  EXPECT_EQ(h->entry_time_ns(*image.map().id(names::encoder_theta1)), 123);

  // theta1 raw 32000 = 6.4 rad is outside the range: the whole frame is refused.
  CanPayload bad{8, {0x00, 0x7D, 0xA0, 0x0F, 0x3C, 0xF6, 0x0A, 0x00}};
  const WriteResult r = write_frame(f, bad, image, 456);
  EXPECT_EQ(r.status, WriteStatus::illegal_value);
  ASSERT_NE(r.entry, nullptr);
  EXPECT_EQ(r.entry->name, "encoder_theta1");
  EXPECT_EQ(image.holding()->get(names::encoder_counter).code, 9u);

  CanPayload short_frame{4, {0x88, 0x13, 0xA0, 0x0F}};
  EXPECT_FALSE(write_frame(f, short_frame, image, 789).ok());
}

}  // namespace
}  // namespace tdh::plc
