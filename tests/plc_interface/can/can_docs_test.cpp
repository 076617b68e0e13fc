#include "can_test_support.hpp"
#include "tdh/config/atomic_file.hpp"
#include "tdh/plc/can_docs.hpp"

#include <gtest/gtest.h>

#include <regex>
#include <sstream>

namespace tdh::plc {
namespace {

std::string checked_in(const std::string& rel) { return config::read_file(std::string(TDH_SOURCE_DIR) + "/" + rel); }

// The checked-in contract files must be what the map generates, byte for
// byte; regenerate with `tdh-regs can docs --out docs/`.
TEST(CanDocs, DbcIsInSyncWithTheMap) {
  EXPECT_EQ(checked_in("docs/register_map.dbc"), generate_dbc(*test::product_can_map()))
      << "docs/register_map.dbc is stale: run tdh-regs can docs --out docs/";
}

TEST(CanDocs, MarkdownIsInSyncWithTheMap) {
  EXPECT_EQ(checked_in("docs/register_map_can.md"), generate_can_markdown(*test::product_can_map()))
      << "docs/register_map_can.md is stale: run tdh-regs can docs --out docs/";
}

// Reads the DBC back as a DBC tool would and checks each signal's layout
// against the map the codecs use.
TEST(CanDocs, DbcSignalsDescribeTheCodecLayout) {
  const auto can = test::product_can_map();
  std::istringstream in(generate_dbc(*can));
  const std::regex bo(R"(^BO_ (\d+) (\w+): (\d) (\w+)$)");
  const std::regex sg(R"re(^ SG_ (\w+) : (\d+)\|(\d+)@([01])([+-]) \(([-0-9.]+),([-0-9.]+)\) \[([-0-9.]+)\|([-0-9.]+)\] "([^"]*)" (\w+)$)re");
  std::string line;
  const CanFrameDef* frame = nullptr;
  std::size_t signals = 0;
  std::smatch m;
  while (std::getline(in, line)) {
    if (std::regex_match(line, m, bo)) {
      frame = can->find_id(static_cast<std::uint32_t>(std::stoul(m[1])), false);
      ASSERT_NE(frame, nullptr) << line;
      EXPECT_EQ(frame->name, m[2]);
      EXPECT_EQ(frame->dlc, std::stoi(m[3]));
      EXPECT_EQ(m[4], frame->direction == CanDirection::tx ? "VISION" : "PLC");
    } else if (std::regex_match(line, m, sg)) {
      ASSERT_NE(frame, nullptr);
      const CanSignal& s = test::signal(*frame, m[1]);
      EXPECT_EQ(s.start_bit, std::stoul(m[2])) << line;
      EXPECT_EQ(s.length, std::stoul(m[3])) << line;
      EXPECT_EQ(m[4] == "1", s.byte_order == ByteOrder::intel) << line;
      EXPECT_EQ(m[5] == "-", s.is_signed) << line;
      if (s.kind == SignalKind::scaled) {
        EXPECT_DOUBLE_EQ(std::stod(m[6]), s.scale) << line;
        EXPECT_DOUBLE_EQ(std::stod(m[8]), s.min) << line;
        EXPECT_DOUBLE_EQ(std::stod(m[9]), s.max) << line;
      }
      EXPECT_EQ(m[10], s.unit);
      ++signals;
    }
  }
  std::size_t expected = 0;
  for (const CanFrameDef& f : can->frames()) expected += f.signals.size();
  EXPECT_EQ(signals, expected);
}

TEST(CanDocs, NumbersAndIdsFormatStably) {
  EXPECT_EQ(format_dbc_number(0.0005), "0.0005");
  EXPECT_EQ(format_dbc_number(0.00001), "0.00001");
  EXPECT_EQ(format_dbc_number(-10), "-10");
  EXPECT_EQ(format_dbc_number(500000), "500000");
  EXPECT_EQ(format_can_id(0x1AB), "0x1AB");
}

}  // namespace
}  // namespace tdh::plc
