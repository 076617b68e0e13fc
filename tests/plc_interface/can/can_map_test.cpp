#include "can_test_support.hpp"
#include "tdh/config/config_error.hpp"

#include <gtest/gtest.h>

namespace tdh::plc {
namespace {

std::shared_ptr<const CanMap> parse(const std::string& frames) {
  return parse_can_map("can:\n  bitrate: 500000\n  frames:\n" + frames, "map.yaml", test::product_registers());
}

// The message of the ConfigError that parsing `frames` throws.
std::string error_of(const std::string& frames) {
  try {
    parse(frames);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

const std::string kGood =
    "    - name: a\n      id: 0x200\n      direction: tx\n      dlc: 8\n      period_ms: 50\n"
    "      signals:\n        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0005}\n";

TEST(CanMap, ProductMapLoads) {
  const auto can = test::product_can_map();
  ASSERT_NE(can->find("plc_encoder"), nullptr);
  EXPECT_EQ(can->find("plc_encoder")->id, 0x110u);
  EXPECT_EQ(can->find("plc_encoder")->direction, CanDirection::rx);
  EXPECT_DOUBLE_EQ(can->find("plc_encoder")->period_s, 0.010);
  EXPECT_EQ(can->find_id(0x180, false)->name, "vision_result_grab");
  EXPECT_EQ(can->find_id(0x180, true), nullptr);
  EXPECT_EQ(can->bitrate(), 500000u);
  // Vision -> PLC: results, status and heartbeat; PLC -> vision: encoder, command, heartbeat, the gripper
  // plane, the job's pipe size and the reference step's pose.
  for (const char* name : {"vision_result_grab", "vision_result_joints", "vision_status", "vision_heartbeat",
                           "plc_encoder", "plc_command", "plc_heartbeat", "plc_setup", "plc_job", "plc_reference"}) {
    EXPECT_NE(can->find(name), nullptr) << name;
  }
}

TEST(CanMap, MinimalMapLoadsWithEntryDefaults) {
  const auto m = parse(kGood);
  const CanSignal& s = m->frames()[0].signals[0];
  EXPECT_EQ(s.unit, "m");
  EXPECT_TRUE(s.is_signed);
  EXPECT_EQ(s.byte_order, ByteOrder::intel);
  EXPECT_DOUBLE_EQ(s.min, -10.0);
  EXPECT_EQ(s.raw_min, -20000);
  EXPECT_EQ(s.invalid_raw, 0x8000u);
}

TEST(CanMap, OverlappingSignalsNameBoth) {
  const std::string e = error_of(kGood + "        - {name: grab_y, start_bit: 8, length: 16, scale: 0.0005}\n");
  EXPECT_NE(e.find("map.yaml: can frame 'a' signal 'grab_y': overlaps signal 'grab_x'"), std::string::npos) << e;
}

TEST(CanMap, MotorolaOverlapIsFoundInPayloadBits) {
  // Motorola MSB at bit 7 with 16 bits covers bytes 0 and 1; an intel signal in byte 1 collides.
  const std::string e = error_of(
      "    - name: m\n      id: 0x201\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: status, start_bit: 7, length: 16, byte_order: motorola}\n"
      "        - {name: fault_code, start_bit: 12, length: 4}\n");
  EXPECT_NE(e.find("signal 'fault_code': overlaps signal 'status'"), std::string::npos) << e;
}

TEST(CanMap, SignalBeyondTheDlc) {
  const std::string e = error_of(
      "    - name: s\n      id: 0x202\n      direction: tx\n      dlc: 2\n      period_ms: 50\n      signals:\n"
      "        - {name: grab_x, start_bit: 8, length: 16, scale: 0.0005}\n");
  EXPECT_NE(e.find("can frame 's' signal 'grab_x': lies beyond the frame's DLC of 2 bytes"), std::string::npos) << e;
}

TEST(CanMap, SignalBeyondTheEightBytes) {
  const std::string e = error_of(
      "    - name: s\n      id: 0x202\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: grab_x, start_bit: 56, length: 16, scale: 0.0005}\n");
  EXPECT_NE(e.find("runs past byte 7"), std::string::npos) << e;
}

TEST(CanMap, DuplicateIds) {
  const std::string dup = kGood + "    - name: b\n      id: 512\n      direction: tx\n      dlc: 8\n      period_ms: 50\n"
                                  "      signals:\n        - {name: grab_y, start_bit: 0, length: 16, scale: 0.0005}\n";
  const std::string e = error_of(dup);
  EXPECT_NE(e.find("can frame 'b': ID 0x200 is used by another frame"), std::string::npos) << e;
}

TEST(CanMap, IdBeyondElevenBits) {
  std::string text = kGood;
  text.replace(text.find("0x200"), 5, "0x800");
  EXPECT_NE(error_of(text).find("ID 0x800 does not fit 11 bits"), std::string::npos);
  text.replace(text.find("direction"), 0, "extended: true\n      ");
  EXPECT_EQ(parse(text)->frames()[0].extended, true);
}

TEST(CanMap, LengthThatCannotHoldTheRange) {
  // grab_x at 0.1 mm over +-10 m needs +-100000: not in 16 bits.
  const std::string e = error_of(
      "    - name: r\n      id: 0x203\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0001}\n");
  EXPECT_NE(e.find("can frame 'r' signal 'grab_x': range [-10, 10] m at scale 0.0001 offset 0 needs raw "
                   "-100000..100000, which 16-bit signed cannot hold"),
            std::string::npos)
      << e;
  // 0..255 in 8 unsigned bits collides with the invalid code 255.
  const std::string e2 = error_of(
      "    - name: r\n      id: 0x203\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: calib_samples, start_bit: 0, length: 8, range: [0, 255]}\n");
  EXPECT_NE(e2.find("255 is the invalid code"), std::string::npos) << e2;
  // An enum whose largest value does not fit.
  const std::string e3 = error_of(
      "    - name: r\n      id: 0x203\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: fault_code, start_bit: 0, length: 3}\n");
  EXPECT_NE(e3.find("signal 'fault_code': 3-bit unsigned cannot hold code 13"), std::string::npos) << e3;  // REFERENCE_REFUSED
}

TEST(CanMap, NamesMustBeRegisterEntries) {
  const std::string e = error_of(
      "    - name: n\n      id: 0x204\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: grab_w, start_bit: 0, length: 16}\n");
  EXPECT_NE(e.find("can frame 'n' signal 'grab_w': no register-map entry of that name"), std::string::npos) << e;
}

TEST(CanMap, DirectionMustMatchTheBlock) {
  const std::string tx_holding = error_of(
      "    - name: d\n      id: 0x205\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: encoder_counter, start_bit: 0, length: 16}\n");
  EXPECT_NE(tx_holding.find("signal 'encoder_counter': a tx (vision -> PLC) frame can only carry input entries"),
            std::string::npos)
      << tx_holding;
  const std::string rx_input = error_of(
      "    - name: d\n      id: 0x205\n      direction: rx\n      dlc: 8\n      signals:\n"
      "        - {name: result_counter, start_bit: 0, length: 16}\n");
  EXPECT_NE(rx_input.find("an rx (PLC -> vision) frame can only carry writable holding entries"), std::string::npos);
}

TEST(CanMap, UnitAndRangeMustAgreeWithTheEntry) {
  const std::string unit = error_of(
      "    - name: u\n      id: 0x206\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0005, unit: mm}\n");
  EXPECT_NE(unit.find("signal 'grab_x': unit 'mm' differs from the entry's 'm'"), std::string::npos) << unit;
  const std::string range = error_of(
      "    - name: u\n      id: 0x206\n      direction: tx\n      dlc: 8\n      period_ms: 50\n      signals:\n"
      "        - {name: grab_x, start_bit: 0, length: 16, scale: 0.001, range: [-20, 20]}\n");
  EXPECT_NE(range.find("lies outside entry range [-10, 10]"), std::string::npos) << range;
}

TEST(CanMap, FrameLevelChecks) {
  EXPECT_NE(error_of("    - name: p\n      id: 0x207\n      direction: tx\n      dlc: 8\n      signals:\n"
                     "        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0005}\n")
                .find("can frame 'p': a tx frame needs a period"),
            std::string::npos);
  EXPECT_NE(error_of("    - name: p\n      id: 0x207\n      direction: rx\n      dlc: 8\n      signals:\n"
                     "        - {name: encoder_counter, start_bit: 0, length: 8}\n")
                .find("an rx counter must carry the whole 16-bit counter"),
            std::string::npos);
  EXPECT_NE(error_of(kGood + "        - {name: grab_x, start_bit: 16, length: 16, scale: 0.0005}\n")
                .find("signal defined twice"),
            std::string::npos);
  EXPECT_NE(error_of("    - name: p\n      id: 0x207\n      direction: tx\n      dlc: 8\n      period_ms: 5\n"
                     "      signals:\n        - {name: grab_x, start_bit: 0, length: 16, scael: 1}\n")
                .find("unknown key"),
            std::string::npos);
}

TEST(CanMap, ASendOnChangeItemThatIsNotANameIsAnErrorNamingTheKey) {
  // Found by fuzz_register_map: an item that is a map (`[status, cmd: x]`)
  // escaped the loader as yaml-cpp's own conversion exception, which ended
  // the program. It is a ConfigError naming the file, the frame's line and
  // the key, as every other mistake in the map.
  const std::string frame =
      "    - name: p\n      id: 0x207\n      direction: tx\n      dlc: 8\n      period_ms: 50\n"
      "      send_on_change: [grab_x, cmd: x]\n"
      "      signals:\n        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0005}\n";
  const std::string e = error_of(frame);
  EXPECT_NE(e.find("map.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("send_on_change"), std::string::npos) << e;
  EXPECT_NE(e.find("not a name"), std::string::npos) << e;
  // A list of names still loads.
  EXPECT_EQ(error_of("    - name: p\n      id: 0x207\n      direction: tx\n      dlc: 8\n      period_ms: 50\n"
                     "      send_on_change: [grab_x]\n"
                     "      signals:\n        - {name: grab_x, start_bit: 0, length: 16, scale: 0.0005}\n"),
            "(no error)");
}

}  // namespace
}  // namespace tdh::plc
