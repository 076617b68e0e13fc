#include "tdh/config/atomic_file.hpp"
#include "tdh/plc/docgen.hpp"

#include <gtest/gtest.h>

namespace tdh::plc {
namespace {

const std::string kRoot = TDH_SOURCE_DIR;

// docs/ is generated from the YAML; regenerate with
// `tdh-regs gen-docs --map config/register_map.yaml --out docs/`.
TEST(DocGen, CommittedDocsAreInSyncWithTheMap) {
  auto map = load_register_map(kRoot + "/config/register_map.yaml");
  EXPECT_EQ(render_register_map_markdown(*map), config::read_file(kRoot + "/docs/register_map.md"))
      << "docs/register_map.md is stale: run tdh-regs gen-docs";
  EXPECT_EQ(render_register_tags_csv(*map), config::read_file(kRoot + "/docs/register_tags.csv"))
      << "docs/register_tags.csv is stale: run tdh-regs gen-docs";
}

TEST(DocGen, MarkdownStatesWordOrderAndBothNotations) {
  auto map = load_register_map(kRoot + "/config/register_map.yaml");
  const std::string md = render_register_map_markdown(*map);
  EXPECT_NE(md.find("**Word order: high word first.**"), std::string::npos);
  EXPECT_NE(md.find("| 4-5 | 300005-300006 | `grab_x` | i32 |"), std::string::npos);
  EXPECT_NE(md.find("| 0 | 400001 | `plc_heartbeat` |"), std::string::npos);
  EXPECT_NE(md.find("```iecst"), std::string::npos);
  // The PLC example reads the whole input block, reserved registers included.
  EXPECT_NE(md.find("Quantity := " + std::to_string(map->input_size())), std::string::npos);
}

TEST(DocGen, CsvHasOneRowPerEntryAndPerBit) {
  auto map = load_register_map(kRoot + "/config/register_map.yaml");
  const std::string csv = render_register_tags_csv(*map);
  std::size_t rows = 0;
  for (char c : csv) rows += c == '\n';
  std::size_t bits = 0;
  for (const auto& e : map->entries()) bits += e.bits.size();
  EXPECT_EQ(rows, 1 + map->entries().size() + bits);
  EXPECT_NE(csv.find("\ngrab_x,input,4,300005,,i32,2,0.0001,m,-10,10,0x80000000,R,per result,"), std::string::npos);
}

TEST(DocGen, NumbersAreShortAndPlain) {
  EXPECT_EQ(format_number(0.0001), "0.0001");
  EXPECT_EQ(format_number(1e-6), "0.000001");
  EXPECT_EQ(format_number(-10), "-10");
  EXPECT_EQ(format_number(4294967.294), "4294967.294");
}

}  // namespace
}  // namespace tdh::plc
