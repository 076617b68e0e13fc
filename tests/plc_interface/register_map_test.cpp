#include "tdh/config/config_error.hpp"
#include "tdh/plc/docgen.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"

#include <gtest/gtest.h>

#include <string>

namespace tdh::plc {
namespace {

const std::string kMapFile = std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml";

// A small map with one entry of each kind; `extra` is appended to the input list.
std::string small_map(const std::string& extra_input = "", const std::string& holding = "") {
  return R"(register_map:
  version: 3
  input:
    - {name: st, address: 0, type: bits, update: x, description: d, bits: [{bit: 0, name: a, description: d}]}
    - {name: big, address: 1, type: i32, scale: 0.001, unit: m, range: [-10, 10], update: x, description: d}
)" + extra_input + R"(  holding:
    - {name: h, address: 0, type: u16, access: RW, range: [0, 100], update: x, description: d}
)" + holding;
}

std::string load_error(const std::string& text) {
  try {
    parse_register_map(text, "test.yaml", {.require_contract_names = false});
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(RegisterMap, ProductMapLoadsWithInputBlockContiguousFromZero) {
  auto map = load_register_map(kMapFile);
  EXPECT_EQ(map->version(), 2);
  EXPECT_EQ(map->input_size(), 65);  // one FC04 of 65 registers reads everything
  EXPECT_LE(map->input_size(), 125);
  // 62 is reserved (set aside for a later entry, reads 0); every other register has its entry.
  for (std::uint16_t a = 0; a < map->input_size(); ++a) {
    const bool reserved = a == 62;
    EXPECT_EQ(map->at(Block::input, a) == nullptr, reserved) << a;
  }
  const Entry* gx = map->find(names::grab_x);
  ASSERT_NE(gx, nullptr);
  EXPECT_EQ(gx->address, 4);
  EXPECT_EQ(gx->type, ValueType::i32);
  EXPECT_EQ(modicon_reference(Block::input, gx->address), 300005u);
  EXPECT_EQ(map->at(Block::input, 5), gx);  // the low word belongs to the same entry
  const Entry* hb = map->find(names::plc_heartbeat);
  ASSERT_NE(hb, nullptr);
  EXPECT_EQ(hb->block, Block::holding);
  EXPECT_TRUE(hb->writable());
  EXPECT_EQ(modicon_reference(Block::holding, hb->address), 400001u);
}

TEST(RegisterMap, ProductMapHasEveryStatusBitOnce) {
  auto map = load_register_map(kMapFile);
  const Entry* st = map->find(names::status);
  ASSERT_NE(st, nullptr);
  for (auto b : names::status_bits) EXPECT_TRUE(st->bit_index(b).has_value()) << b;
  EXPECT_EQ(*st->bit_index(names::bit_online), 0u);
  EXPECT_EQ(*st->bit_index(names::bit_results_valid), 1u);
}

TEST(RegisterMap, TopLevelCanSectionIsLeftToTheCanSide) {
  auto map = parse_register_map(small_map() + "can:\n  anything: [1, 2]\n", "t.yaml", {.require_contract_names = false});
  EXPECT_EQ(map->entries().size(), 3u);
}

TEST(RegisterMap, SmallMapIndexesByNameAndAddress) {
  auto map = parse_register_map(small_map(), "t.yaml", {.require_contract_names = false});
  EXPECT_EQ(map->input_size(), 3);
  EXPECT_EQ(map->holding_size(), 1);
  EXPECT_EQ(map->find("big")->address, 1);
  EXPECT_EQ(map->at(Block::input, 2)->name, "big");
  EXPECT_EQ(map->at(Block::holding, 1), nullptr);
}

TEST(RegisterMap, OverlapNamesBothEntries) {
  std::string err = load_error(small_map("    - {name: clash, address: 2, type: u16, range: [0, 1], update: x, description: d}\n"));
  EXPECT_NE(err.find("clash"), std::string::npos) << err;
  EXPECT_NE(err.find("overlaps entry 'big'"), std::string::npos) << err;
}

TEST(RegisterMap, DuplicateNameIsRejected) {
  std::string err = load_error(small_map("    - {name: big, address: 3, type: u16, range: [0, 1], update: x, description: d}\n"));
  EXPECT_NE(err.find("'big'"), std::string::npos) << err;
  EXPECT_NE(err.find("duplicate name"), std::string::npos) << err;
}

TEST(RegisterMap, UnknownTypeIsRejected) {
  std::string err = load_error(small_map("    - {name: odd, address: 3, type: u64, range: [0, 1], update: x, description: d}\n"));
  EXPECT_NE(err.find("type"), std::string::npos) << err;
  EXPECT_NE(err.find("u64"), std::string::npos) << err;
}

TEST(RegisterMap, RangeTheTypeCannotHoldNamesTheEntry) {
  // 100 m at 1 mm needs code 100000, beyond i16.
  std::string err =
      load_error(small_map("    - {name: far, address: 3, type: i16, scale: 0.001, range: [-100, 100], update: x, description: d}\n"));
  EXPECT_NE(err.find("'far'"), std::string::npos) << err;
  EXPECT_NE(err.find("needs codes -100000..100000"), std::string::npos) << err;
}

TEST(RegisterMap, RangeBeyondEvery64BitCodeIsAnErrorNotAnOverflow) {
  // Found by the register_map fuzz target: 1e44 had no 64-bit code to
  // convert to (undefined behaviour) before the check could refuse it.
  std::string err = load_error(
      small_map("    - {name: huge, address: 3, type: u32, range: [-1e44, 6.5e44], update: x, description: d}\n"));
  EXPECT_NE(err.find("'huge'"), std::string::npos) << err;
  EXPECT_NE(err.find("needs codes -1e+44..6.5e+44, type u32 holds 0..4294967294"), std::string::npos) << err;
}

TEST(RegisterMap, RangeReachingTheInvalidCodeIsRejected) {
  std::string err = load_error(small_map("    - {name: full, address: 3, type: u16, range: [0, 65535], update: x, description: d}\n"));
  EXPECT_NE(err.find("'full'"), std::string::npos) << err;
  EXPECT_NE(err.find("invalid code"), std::string::npos) << err;
  // The same range is fine for a counter, which has no invalid code.
  EXPECT_EQ(load_error(small_map(
                "    - {name: full, address: 3, type: u16, wraps: true, range: [0, 65535], update: x, description: d}\n")),
            "");
}

TEST(RegisterMap, BitOutsideItsWordIsRejected) {
  std::string err = load_error(small_map(
      "    - {name: flags, address: 3, type: bits, update: x, description: d, bits: [{bit: 16, name: hi, description: d}]}\n"));
  EXPECT_NE(err.find("'flags'"), std::string::npos) << err;
  EXPECT_NE(err.find("bit 16"), std::string::npos) << err;
}

TEST(RegisterMap, AddressBeyondTheLastRegisterIsRejected) {
  std::string err = load_error(small_map(
      "", "    - {name: top, address: 65535, type: u32, access: RW, range: [0, 1], update: x, description: d}\n"));
  EXPECT_NE(err.find("'top'"), std::string::npos) << err;
  EXPECT_NE(err.find("beyond"), std::string::npos) << err;
}

TEST(RegisterMap, GapInInputBlockIsReservedAndReadsZero) {
  // Numbers set aside for later entries: the block still reads whole with one FC04.
  auto map = parse_register_map(small_map("    - {name: far, address: 5, type: u16, range: [0, 1], update: x, description: d}\n"),
                                "gap.yaml", {.require_contract_names = false});
  EXPECT_EQ(map->input_size(), 6);
  EXPECT_EQ(map->at(Block::input, 3), nullptr);
  EXPECT_EQ(map->at(Block::input, 4), nullptr);
  RegisterImage image(map);
  std::uint16_t words[6] = {9, 9, 9, 9, 9, 9};
  ASSERT_TRUE(image.read_words(Block::input, 0, words));
  EXPECT_EQ(words[3], 0);
  EXPECT_EQ(words[4], 0);
  EXPECT_NE(render_register_map_markdown(*map).find("| 3-4 | 300004-300005 | *reserved* |"), std::string::npos);
}

TEST(RegisterMap, WritableInputIsRejected) {
  std::string err =
      load_error(small_map("    - {name: w, address: 3, type: u16, access: RW, range: [0, 1], update: x, description: d}\n"));
  EXPECT_NE(err.find("'w'"), std::string::npos) << err;
  EXPECT_NE(err.find("read-only"), std::string::npos) << err;
}

TEST(RegisterMap, PublishedMapVersionMustBeTheMapsVersion) {
  // The box serves map_version from its initial value; clients compare it with
  // `version` of their copy, so a map that says two numbers is refused.
  std::string err = load_error(small_map(
      "    - {name: map_version, address: 3, type: u16, range: [0, 65534], initial: 1, update: x, description: d}\n"));
  EXPECT_NE(err.find("'map_version' initial"), std::string::npos) << err;
  EXPECT_NE(err.find("must equal register_map.version (3)"), std::string::npos) << err;
  EXPECT_EQ(load_error(small_map(
                "    - {name: map_version, address: 3, type: u16, range: [0, 65534], initial: 3, update: x, description: d}\n")),
            "");
}

TEST(RegisterMap, MissingContractEntryIsNamed) {
  try {
    parse_register_map(small_map(), "t.yaml");
    FAIL() << "expected an error";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("missing entry 'status'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tdh::plc
