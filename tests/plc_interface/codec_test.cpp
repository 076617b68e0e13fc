#include "tdh/plc/codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace tdh::plc {
namespace {

Entry make(ValueType t, double scale, double lo, double hi) {
  Entry e;
  e.name = "x";
  e.type = t;
  e.scale = scale;
  e.min = lo;
  e.max = hi;
  return e;
}

TEST(Codec, I32IsScaledAndHighWordFirst) {
  Entry e = make(ValueType::i32, 0.0001, -10, 10);
  Encoded enc = encode(e, 1.2345);
  EXPECT_EQ(enc.status, CodecStatus::ok);
  EXPECT_EQ(enc.words[0], 0x0000);  // 12345 = 0x00003039
  EXPECT_EQ(enc.words[1], 0x3039);
  enc = encode(e, -0.0001);  // -1 = 0xFFFFFFFF
  EXPECT_EQ(enc.words[0], 0xFFFF);
  EXPECT_EQ(enc.words[1], 0xFFFF);
  enc = encode(e, 7.0);  // 70000 = 0x00011170
  EXPECT_EQ(enc.words[0], 0x0001);
  EXPECT_EQ(enc.words[1], 0x1170);
  Decoded d = decode(e, enc.words);
  EXPECT_TRUE(d.valid());
  EXPECT_DOUBLE_EQ(d.value, 7.0);
}

TEST(Codec, RoundsHalfAwayFromZero) {
  Entry e = make(ValueType::i16, 1.0, -100, 100);
  EXPECT_EQ(static_cast<std::int16_t>(encode(e, 2.5).words[0]), 3);
  EXPECT_EQ(static_cast<std::int16_t>(encode(e, -2.5).words[0]), -3);
  EXPECT_EQ(static_cast<std::int16_t>(encode(e, 2.4999).words[0]), 2);
  EXPECT_EQ(static_cast<std::int16_t>(encode(e, -0.5).words[0]), -1);
}

TEST(Codec, NanAndOutOfRangeWriteTheInvalidCodeNeverAValue) {
  Entry e = make(ValueType::i32, 0.0001, -10, 10);
  Encoded nan = encode(e, std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(nan.status, CodecStatus::not_finite);
  EXPECT_FALSE(nan.valid());
  EXPECT_EQ(join_words(nan.words[0], nan.words[1]), 0x80000000u);
  Encoded far = encode(e, 10.0001);
  EXPECT_EQ(far.status, CodecStatus::out_of_range);
  EXPECT_EQ(join_words(far.words[0], far.words[1]), 0x80000000u);
  EXPECT_EQ(decode(e, far.words).status, CodecStatus::invalid_code);
  EXPECT_TRUE(std::isnan(decode(e, far.words).value));

  Entry u = make(ValueType::u16, 0.01, 0, 100);
  EXPECT_EQ(encode(u, -1).words[0], 0xFFFF);
  Entry s = make(ValueType::i16, 0.0001, -1, 1);
  EXPECT_EQ(encode(s, std::numeric_limits<double>::infinity()).words[0], 0x8000);
}

TEST(Codec, SaturatingEntriesClampToTheLimit) {
  Entry e = make(ValueType::u16, 0.001, 0, 65.534);
  e.out_of_range = OutOfRange::saturate;
  Encoded enc = encode(e, 1000.0);
  EXPECT_EQ(enc.status, CodecStatus::saturated);
  EXPECT_EQ(enc.words[0], 65534);
  EXPECT_EQ(encode(e, -3.0).words[0], 0);
  // NaN is never saturated.
  EXPECT_EQ(encode(e, std::nan("")).words[0], 0xFFFF);
}

TEST(Codec, RoundingAtTheLimitStaysInRange) {
  Entry e = make(ValueType::u16, 0.01, 0, 100);
  EXPECT_EQ(encode(e, 100.0).words[0], 10000);
  EXPECT_EQ(encode(e, 99.996).words[0], 10000);
}

TEST(Codec, DecodeFlagsCodesOutsideTheRange) {
  Entry e = make(ValueType::i16, 0.0001, -1, 1);
  std::uint16_t w[1] = {20000};  // 2.0 > max
  EXPECT_EQ(decode(e, w).status, CodecStatus::out_of_range);
  w[0] = static_cast<std::uint16_t>(-10000);
  EXPECT_TRUE(decode(e, w).valid());
  EXPECT_DOUBLE_EQ(decode(e, w).value, -1.0);
}

TEST(Codec, EnumRejectsUndefinedValues) {
  Entry e = make(ValueType::enumeration, 1, 0, 2);
  e.enum_values = {{0, "A", ""}, {2, "C", ""}};
  EXPECT_EQ(encode(e, 2).status, CodecStatus::ok);
  EXPECT_EQ(encode(e, 1).status, CodecStatus::not_in_enum);
  EXPECT_EQ(encode(e, 1).words[0], 0xFFFF);
  std::uint16_t w[1] = {1};
  EXPECT_EQ(decode(e, w).status, CodecStatus::not_in_enum);
}

TEST(Codec, CountersWrapAndHaveNoInvalidCode) {
  Entry e = make(ValueType::u16, 1, 0, 65535);
  e.wraps = true;
  EXPECT_FALSE(e.invalid_code().has_value());
  std::uint16_t w[1] = {0xFFFF};
  EXPECT_TRUE(decode(e, w).valid());
  EXPECT_EQ(decode(e, w).value, 65535);
}

TEST(Codec, F32MirrorIsIeeeHighWordFirstAndNanWhenInvalid) {
  Entry e = make(ValueType::f32, 1, -10, 10);
  Encoded enc = encode(e, 1.5);  // 0x3FC00000
  EXPECT_EQ(enc.words[0], 0x3FC0);
  EXPECT_EQ(enc.words[1], 0x0000);
  EXPECT_EQ(join_words(encode(e, 11).words[0], encode(e, 11).words[1]), 0x7FC00000u);
  EXPECT_FALSE(decode(e, encode(e, 11).words).valid());
  EXPECT_FLOAT_EQ(static_cast<float>(decode(e, encode(e, -2.25).words).value), -2.25f);
}

TEST(Codec, BitFieldKeepsEveryBitAndFlagsUndefinedOnes) {
  Entry e = make(ValueType::bits, 1, 0, 65535);
  e.bits = {{0, "a", ""}, {3, "d", ""}};
  std::uint16_t w[1] = {0x0009};
  EXPECT_TRUE(decode(e, w).valid());
  w[0] = 0x0002;
  EXPECT_EQ(decode(e, w).status, CodecStatus::not_in_enum);
}

}  // namespace
}  // namespace tdh::plc

namespace tdh::plc {
namespace {

TEST(BlockCodec, EncodeByNameThenDecodeTheWholeBlock) {
  auto map = load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  std::vector<std::uint16_t> hold(map->holding_size(), 0);
  EXPECT_EQ(encode_into(*map, "encoder_theta1", -0.25, hold), CodecStatus::ok);
  EXPECT_EQ(encode_into(*map, "encoder_d2", 1e9, hold), CodecStatus::out_of_range);
  EXPECT_EQ(encode_into(*map, "no_such_entry", 1, hold), CodecStatus::out_of_range);
  auto dec = decode_block(*map, Block::holding, hold);
  EXPECT_DOUBLE_EQ(dec[*map->id("encoder_theta1")].value, -0.25);
  EXPECT_EQ(dec[*map->id("encoder_d2")].status, CodecStatus::invalid_code);  // flagged, not obeyed
  EXPECT_EQ(dec[*map->id("grab_x")].status, CodecStatus::wrong_size);        // other block
}

}  // namespace
}  // namespace tdh::plc
