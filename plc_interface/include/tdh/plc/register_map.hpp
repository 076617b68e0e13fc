#pragma once
// The register map: the single source of the PLC contract, loaded from
// config/register_map.yaml. Every entry lives in one of two Modbus blocks:
// input registers (vision -> PLC, read with FC04) and holding registers
// (PLC -> vision, written with FC06/FC16 and read back with FC03).
//
// Conventions fixed here for every transport and every document:
//  - addresses are 0-based protocol addresses (input 0 = 300001, holding 0 = 400001);
//  - 32-bit values span two registers, HIGH WORD FIRST (big-endian word order,
//    the register at the lower address holds bits 31..16);
//  - SI value = code * scale; encoding rounds half away from zero (std::round);
//  - every non-counter entry has an "invalid" code (see invalid_code()) that is
//    published instead of a NaN or out-of-range value.
//
//   auto map = tdh::plc::load_register_map("config/register_map.yaml");
//   const Entry* e = map->find("grab_x");
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace tdh::config {
class YamlReader;
}

namespace tdh::plc {

enum class Block : std::uint8_t { input, holding };
enum class ValueType : std::uint8_t { u16, i16, u32, i32, f32, bits, enumeration };
enum class Access : std::uint8_t { read_only, read_write };
// What the publisher's encoder does with a finite value outside the range.
enum class OutOfRange : std::uint8_t { invalid, saturate };

std::string_view to_string(Block b);
std::string_view to_string(ValueType t);  // "u16", ..., "bits", "enum"
std::string_view to_string(Access a);     // "R", "RW"

struct BitDef {
  unsigned bit = 0;  // 0 = least significant bit of the 16-bit word
  std::string name;
  std::string description;
};

struct EnumValue {
  std::uint16_t value = 0;
  std::string name;
  std::string description;
};

// Index of an entry in RegisterMap::entries(); stable for the map's lifetime.
using EntryId = std::uint32_t;

struct Entry {
  std::string name;
  Block block = Block::input;
  std::uint16_t address = 0;  // 0-based protocol address of the first register
  ValueType type = ValueType::u16;
  double scale = 1.0;        // SI value = code * scale
  std::string unit;          // SI unit of the decoded value ("m", "rad", "s", "" for counts)
  double min = 0.0;          // valid SI range, inclusive
  double max = 0.0;
  Access access = Access::read_only;
  std::string update;        // update rate as documented ("per result", "10 Hz", "on change", ...)
  std::string description;
  bool wraps = false;        // a counter: every code is valid, it wraps to 0 after the top
  OutOfRange out_of_range = OutOfRange::invalid;
  std::optional<double> initial;  // value at start-up; absent: the invalid code
  std::vector<BitDef> bits;
  std::vector<EnumValue> enum_values;

  unsigned word_count() const { return is_32bit() ? 2u : 1u; }
  bool is_32bit() const { return type == ValueType::u32 || type == ValueType::i32 || type == ValueType::f32; }
  bool writable() const { return access == Access::read_write; }
  // The code published when the value is invalid (NaN, out of range, not yet
  // known), as the raw 32-bit pattern (16-bit types use the low word):
  // u16/enum 0xFFFF, i16 0x8000, u32 0xFFFFFFFF, i32 0x80000000, f32 NaN 0x7FC00000.
  // Counters (wraps) and bit fields have none.
  std::optional<std::uint32_t> invalid_code() const;
  std::optional<unsigned> bit_index(std::string_view bit_name) const;
  const EnumValue* enum_by_name(std::string_view n) const;
  const EnumValue* enum_by_value(std::uint16_t v) const;
};

// 1-based Modicon reference: input 0 -> 300001, holding 0 -> 400001.
std::uint32_t modicon_reference(Block b, std::uint16_t address);

class RegisterMap {
 public:
  // Validates and indexes; throws config::ConfigError naming `source` and the entry.
  RegisterMap(std::vector<Entry> entries, std::uint16_t version, std::string title, std::string source);

  const std::vector<Entry>& entries() const { return entries_; }
  const Entry& entry(EntryId id) const { return entries_[id]; }
  std::optional<EntryId> id(std::string_view name) const;
  const Entry* find(std::string_view name) const;
  // The entry that covers a register, or nullptr for a gap.
  const Entry* at(Block b, std::uint16_t address) const;
  std::optional<EntryId> id_at(Block b, std::uint16_t address) const;
  // Number of registers of the block (highest used address + 1). One FC04
  // of input_size() registers reads the whole input block; its registers
  // without an entry are reserved and read 0.
  std::uint16_t block_size(Block b) const { return b == Block::input ? input_size_ : holding_size_; }
  std::uint16_t input_size() const { return input_size_; }
  std::uint16_t holding_size() const { return holding_size_; }
  std::uint16_t version() const { return version_; }
  const std::string& title() const { return title_; }
  const std::string& source() const { return source_; }
  // Entries of a block ordered by address.
  std::vector<EntryId> block_entries(Block b) const;

 private:
  std::vector<Entry> entries_;
  std::unordered_map<std::string, EntryId> by_name_;
  std::vector<std::int32_t> input_owner_;    // address -> entry id, -1 gap
  std::vector<std::int32_t> holding_owner_;
  std::uint16_t input_size_ = 0;
  std::uint16_t holding_size_ = 0;
  std::uint16_t version_ = 0;
  std::string title_;
  std::string source_;
};

struct MapLoadOptions {
  // Require every name the box itself reads or writes (tdh/plc/names.hpp).
  // The product's map must have them; small test maps may not.
  bool require_contract_names = true;
};

// Loads config/register_map.yaml. The top-level `register_map` section is
// ours; other top-level sections (e.g. `can`, read by the CAN side) are left
// alone. Throws config::ConfigError naming the file and the entry.
std::shared_ptr<const RegisterMap> load_register_map(const std::string& file, MapLoadOptions options = {});
std::shared_ptr<const RegisterMap> parse_register_map(const std::string& yaml_text, const std::string& name,
                                                      MapLoadOptions options = {});
std::shared_ptr<const RegisterMap> parse_register_map(const config::YamlReader& root, MapLoadOptions options = {});

}  // namespace tdh::plc
