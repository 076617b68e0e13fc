// The text and the JSON number of every entry type, as tdh-regs prints them:
// at the resolution of the code, never with the binary noise of code * scale.
#include "tdh/plc/codec.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/plc/value_text.hpp"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <string>

namespace tdh::plc {
namespace {

const RegisterMap& product_map() {
  static auto map = load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return *map;
}

// The published value of `name` for `v` in SI units, decoded as a client does.
Decoded published(const char* name, double v) {
  const Entry& e = *product_map().find(name);
  const Encoded enc = encode(e, v);
  return decode(e, std::span<const std::uint16_t>(enc.words.data(), e.word_count()));
}

std::string text(const char* name, double v) { return value_text(*product_map().find(name), published(name, v)); }
double number(const char* name, double v) { return value_number(*product_map().find(name), published(name, v)); }

// What JSON prints for a double (nlohmann uses the shortest round trip too).
std::string shortest(double v) {
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, end);
}

TEST(ValueText, DecimalsFollowTheScale) {
  EXPECT_EQ(resolution_decimals(1.0), 0);
  EXPECT_EQ(resolution_decimals(0.01), 2);
  EXPECT_EQ(resolution_decimals(0.001), 3);
  EXPECT_EQ(resolution_decimals(0.0001), 4);
  EXPECT_EQ(resolution_decimals(0.00001), 5);
  EXPECT_EQ(resolution_decimals(0.000001), 6);
  EXPECT_EQ(resolution_decimals(0.5), 1);     // CAN calib_progress
  EXPECT_EQ(resolution_decimals(0.0005), 4);  // CAN grab point
  EXPECT_EQ(resolution_decimals(0.004), 3);   // CAN detection_quality
  EXPECT_EQ(resolution_decimals(0.0002), 4);
  EXPECT_EQ(resolution_decimals(10.0), 0);
  EXPECT_EQ(resolution_decimals(1.0 / 3.0), 2);  // 0.33: one digit beyond its first
}

TEST(ValueText, I32AtTenthOfAMillimetreHasFourDecimals) {
  // code 1810 * 0.0001 is 0.18100000000000002 in binary.
  EXPECT_EQ(text("grab_x", 0.181), "0.1810");
  EXPECT_EQ(shortest(number("grab_x", 0.181)), "0.181");
  EXPECT_EQ(text("grab_x", 0.0107), "0.0107");
  EXPECT_EQ(text("grab_x", -1.75), "-1.7500");
  EXPECT_EQ(text("grab_x", 0.0), "0.0000");
  EXPECT_EQ(text("grab_x", -0.00004), "0.0000");  // rounds to code 0: no "-0.0000"
  EXPECT_EQ(text("grab_x", 10.0), "10.0000");
}

TEST(ValueText, I32AtMicroradiansHasSixDecimals) {
  EXPECT_EQ(text("setpoint_theta1", -0.041222), "-0.041222");
  EXPECT_EQ(shortest(number("setpoint_theta1", -0.041222)), "-0.041222");
  EXPECT_EQ(text("setpoint_theta3", -1.570796), "-1.570796");
  EXPECT_EQ(shortest(number("setpoint_theta3", -1.570796)), "-1.570796");
  EXPECT_EQ(text("encoder_d2", 0.84321), "0.84321");  // 1e-5 m: five decimals
}

TEST(ValueText, I16AndU16ScaledAndCounts) {
  EXPECT_EQ(text("axis_x", 0.0107), "0.0107");
  EXPECT_EQ(shortest(number("axis_x", 0.0107)), "0.0107");
  EXPECT_EQ(text("axis_z", -1.0), "-1.0000");
  EXPECT_EQ(text("detection_quality", 0.93), "0.9300");
  EXPECT_EQ(text("calib_progress", 42.5), "42.50");
  EXPECT_EQ(text("stereo_points", 128), "128");
  EXPECT_EQ(number("stereo_points", 128), 128.0);
  EXPECT_TRUE(integral_values(*product_map().find("stereo_points")));
  EXPECT_FALSE(integral_values(*product_map().find("axis_x")));
  EXPECT_EQ(text("vision_heartbeat", 65535), "65535");  // counter: every code valid
}

TEST(ValueText, U32Seconds) {
  EXPECT_EQ(text("capture_time", 12.5), "12.500");
  EXPECT_EQ(text("capture_time", 4294967.294), "4294967.294");
  EXPECT_EQ(shortest(number("capture_time", 1234.567)), "1234.567");
}

TEST(ValueText, F32MirrorAtFloatPrecision) {
  // The float nearest 0.181 is 0.180999994277954...; its shortest text is 0.181.
  EXPECT_EQ(text("grab_x_f32", 0.181), "0.181");
  EXPECT_EQ(shortest(number("grab_x_f32", 0.181)), "0.181");
  EXPECT_EQ(text("grab_y_f32", 1.7499), "1.7499");
  EXPECT_EQ(text("grab_z_f32", -0.5), "-0.5");
  EXPECT_FALSE(integral_values(*product_map().find("grab_x_f32")));
}

TEST(ValueText, InvalidCodesSayWhy) {
  EXPECT_EQ(text("grab_x", std::nan("")), "INVALID(invalid code)");
  EXPECT_TRUE(std::isnan(number("grab_x", std::nan(""))));
  EXPECT_EQ(text("axis_x", 2.0), "INVALID(invalid code)");  // out of range: published as the invalid code
  EXPECT_EQ(text("grab_x_f32", std::nan("")), "INVALID(invalid code)");
  EXPECT_EQ(text("stereo_points", std::nan("")), "INVALID(invalid code)");
  // A code inside the type but outside the range is refused on decoding.
  const Entry& ax = *product_map().find("axis_x");
  const std::uint16_t w = 20000;  // 2.0 at 0.0001
  EXPECT_EQ(value_text(ax, decode(ax, std::span<const std::uint16_t>(&w, 1))), "INVALID(out of range)");
}

TEST(ValueText, EnumsByName) {
  EXPECT_EQ(text("fault_code", 0), "NONE");
  EXPECT_EQ(text("fault_code", 6), "PLC_LINK_LOST");
  EXPECT_EQ(number("fault_code", 6), 6.0);
  const Entry& fc = *product_map().find("fault_code");
  const std::uint16_t w = 99;
  EXPECT_EQ(value_text(fc, decode(fc, std::span<const std::uint16_t>(&w, 1))), "INVALID(not defined)");
}

TEST(ValueText, BitFieldsAsCodeNamesAndFlags) {
  const Entry& st = *product_map().find("status");
  const std::uint16_t w = 0x041F;  // online, results_valid, both cameras, calibrated, plc_link_ok
  const Decoded d = decode(st, std::span<const std::uint16_t>(&w, 1));
  EXPECT_EQ(value_text(st, d), "0x041F");
  EXPECT_EQ(value_number(st, d), 0x041F);
  EXPECT_EQ(set_bit_names(st, d.code, ","), "online,results_valid,camera_left_ok,camera_right_ok,calibrated,plc_link_ok");
  EXPECT_EQ(set_bit_names(st, 0, ","), "-");
  // One character per bit 0..11, the bit's hex digit when set: fixed width.
  EXPECT_EQ(flag_string(st, d.code), "01234.....A.");
  EXPECT_EQ(flag_string(st, 0), "............");
  EXPECT_EQ(flag_string(st, 0x0FFF), "0123456789AB");
}

TEST(ValueText, FlagLegendNamesEveryBitWithinTheWidth) {
  const Entry& st = *product_map().find("status");
  const std::string legend = flag_legend(st, 100);
  EXPECT_EQ(legend.rfind("status flags: 0 online 1 results_valid", 0), 0u) << legend;
  EXPECT_NE(legend.find("A plc_link_ok"), std::string::npos) << legend;
  EXPECT_NE(legend.find("B fault"), std::string::npos) << legend;
  std::size_t start = 0;
  int lines = 0;
  for (std::size_t nl; (nl = legend.find('\n', start)) != std::string::npos; start = nl + 1, ++lines) {
    EXPECT_LE(nl - start, 100u) << legend;
  }
  EXPECT_EQ(start, legend.size());  // ends with a newline
  EXPECT_GE(lines, 2);              // twelve bits do not fit one line of 100
}

TEST(ValueText, FormatFixedRoundsHalfAwayFromZero) {
  EXPECT_EQ(format_fixed(0.125, 2), "0.13");
  EXPECT_EQ(format_fixed(-0.125, 2), "-0.13");
  EXPECT_EQ(format_fixed(-0.0001, 2), "0.00");
  EXPECT_EQ(format_scaled(0.0005 * 3, 0.0005), "0.0015");
}

}  // namespace
}  // namespace tdh::plc
