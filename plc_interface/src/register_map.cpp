#include "tdh/plc/register_map.hpp"

#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/plc/codec.hpp"
#include "tdh/plc/names.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

namespace tdh::plc {

std::string_view to_string(Block b) { return b == Block::input ? "input" : "holding"; }

std::string_view to_string(ValueType t) {
  switch (t) {
    case ValueType::u16: return "u16";
    case ValueType::i16: return "i16";
    case ValueType::u32: return "u32";
    case ValueType::i32: return "i32";
    case ValueType::f32: return "f32";
    case ValueType::bits: return "bits";
    case ValueType::enumeration: return "enum";
  }
  return "?";
}

std::string_view to_string(Access a) { return a == Access::read_only ? "R" : "RW"; }

std::uint32_t modicon_reference(Block b, std::uint16_t address) {
  return (b == Block::input ? 300001u : 400001u) + address;
}

std::optional<std::uint32_t> Entry::invalid_code() const {
  if (wraps) return std::nullopt;
  switch (type) {
    case ValueType::u16:
    case ValueType::enumeration: return 0xFFFFu;
    case ValueType::i16: return 0x8000u;
    case ValueType::u32: return 0xFFFFFFFFu;
    case ValueType::i32: return 0x80000000u;
    case ValueType::f32: return 0x7FC00000u;
    case ValueType::bits: return std::nullopt;
  }
  return std::nullopt;
}

std::optional<unsigned> Entry::bit_index(std::string_view bit_name) const {
  for (const auto& b : bits) {
    if (b.name == bit_name) return b.bit;
  }
  return std::nullopt;
}

const EnumValue* Entry::enum_by_name(std::string_view n) const {
  for (const auto& v : enum_values) {
    if (v.name == n) return &v;
  }
  return nullptr;
}

const EnumValue* Entry::enum_by_value(std::uint16_t value) const {
  for (const auto& v : enum_values) {
    if (v.value == value) return &v;
  }
  return nullptr;
}

namespace {

[[noreturn]] void fail_entry(const std::string& source, const Entry& e, const std::string& what) {
  throw config::ConfigError(source, std::string(to_string(e.block)) + " entry '" + e.name + "'", what);
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(12);
  os << v;
  return os.str();
}

// Codes a type can carry as a value (its invalid code excluded unless it wraps).
CodeRange type_codes(const Entry& e) {
  switch (e.type) {
    case ValueType::u16:
    case ValueType::enumeration: return {0, e.wraps ? 65535 : 65534};
    case ValueType::i16: return {e.wraps ? -32768 : -32767, 32767};
    case ValueType::u32: return {0, e.wraps ? 4294967295LL : 4294967294LL};
    case ValueType::i32: return {e.wraps ? -2147483648LL : -2147483647LL, 2147483647LL};
    case ValueType::bits: return {0, 65535};
    case ValueType::f32: return {std::numeric_limits<std::int64_t>::min(), std::numeric_limits<std::int64_t>::max()};
  }
  return {0, 0};
}

void validate_entry(const std::string& source, Entry& e, std::uint32_t block_limit) {
  if (e.name.empty()) fail_entry(source, e, "empty name");
  for (char c : e.name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) {
      fail_entry(source, e, "name must use letters, digits and '_' only (it becomes a PLC tag)");
    }
  }
  if (!(e.scale > 0.0) || !std::isfinite(e.scale)) fail_entry(source, e, "scale must be a positive number");
  if (std::uint32_t{e.address} + e.word_count() > block_limit) {
    fail_entry(source, e, "address " + std::to_string(e.address) + " + " + std::to_string(e.word_count()) +
                              " register(s) is beyond the last Modbus address");
  }
  if (e.block == Block::input && e.access == Access::read_write) {
    fail_entry(source, e, "input registers are read-only for the PLC; use access R");
  }
  if (e.wraps && !(e.type == ValueType::u16 || e.type == ValueType::u32)) {
    fail_entry(source, e, "only u16 and u32 counters can wrap");
  }
  if (e.type == ValueType::bits) {
    if (e.bits.empty()) fail_entry(source, e, "a bit field needs a 'bits' list");
    std::set<unsigned> seen_bits;
    std::set<std::string> seen_names;
    for (const auto& b : e.bits) {
      if (b.bit > 15) fail_entry(source, e, "bit '" + b.name + "' is bit " + std::to_string(b.bit) + ", outside the 16-bit word (0..15)");
      if (!seen_bits.insert(b.bit).second) fail_entry(source, e, "bit " + std::to_string(b.bit) + " defined twice");
      if (!seen_names.insert(b.name).second) fail_entry(source, e, "bit name '" + b.name + "' defined twice");
    }
    e.min = 0;
    e.max = 65535;
    e.scale = 1.0;
    return;
  }
  if (!e.bits.empty()) fail_entry(source, e, "'bits' given for a " + std::string(to_string(e.type)) + " entry");
  if (e.type == ValueType::enumeration) {
    if (e.enum_values.empty()) fail_entry(source, e, "an enum needs an 'enum' list");
    std::set<std::uint16_t> seen_values;
    std::set<std::string> seen_names;
    for (const auto& v : e.enum_values) {
      if (v.value == 0xFFFFu) fail_entry(source, e, "enum value 65535 is the invalid code");
      if (!seen_values.insert(v.value).second) fail_entry(source, e, "enum value " + std::to_string(v.value) + " defined twice");
      if (!seen_names.insert(v.name).second) fail_entry(source, e, "enum name '" + v.name + "' defined twice");
    }
    auto [lo, hi] = std::minmax_element(e.enum_values.begin(), e.enum_values.end(),
                                        [](const EnumValue& a, const EnumValue& b) { return a.value < b.value; });
    e.min = lo->value;
    e.max = hi->value;
    e.scale = 1.0;
  } else if (!e.enum_values.empty()) {
    fail_entry(source, e, "'enum' given for a " + std::string(to_string(e.type)) + " entry");
  }
  if (!(e.min <= e.max)) fail_entry(source, e, "range [" + fmt(e.min) + ", " + fmt(e.max) + "] is empty");
  if (e.type == ValueType::f32) {
    if (std::abs(e.min / e.scale) > 3.4e38 || std::abs(e.max / e.scale) > 3.4e38) {
      fail_entry(source, e, "range does not fit a 32-bit float");
    }
  } else {
    // In double first: a range far beyond any register's codes (1e44 at
    // scale 1) has no 64-bit code to convert to (code_range).
    const double need_min = std::round(e.min / e.scale), need_max = std::round(e.max / e.scale);
    CodeRange have = type_codes(e);
    if (!(need_min >= static_cast<double>(have.min) && need_max <= static_cast<double>(have.max))) {
      fail_entry(source, e, "range [" + fmt(e.min) + ", " + fmt(e.max) + "] " + e.unit + " at scale " + fmt(e.scale) +
                                " needs codes " + fmt(need_min) + ".." + fmt(need_max) + ", type " +
                                std::string(to_string(e.type)) + " holds " + std::to_string(have.min) + ".." +
                                std::to_string(have.max) + (e.wraps ? "" : " (its invalid code excluded)"));
    }
  }
  if (e.initial) {
    Encoded enc = encode(e, *e.initial);
    if (enc.status != CodecStatus::ok) fail_entry(source, e, "initial value " + fmt(*e.initial) + " is not a valid value");
  }
}

std::vector<Entry> parse_block(const config::YamlReader& section, Block block) {
  std::vector<Entry> out;
  const std::string key = block == Block::input ? "input" : "holding";
  for (const auto& r : section.sequence(key)) {
    r.reject_unknown_keys({"name", "address", "type", "scale", "unit", "range", "access", "update", "description",
                           "bits", "enum", "wraps", "out_of_range", "initial"});
    Entry e;
    e.block = block;
    e.name = r.get<std::string>("name");
    e.address = static_cast<std::uint16_t>(r.get<int>("address", {.min = 0, .max = 65535}));
    std::string type = r.get_enum("type", {"u16", "i16", "u32", "i32", "f32", "bits", "enum"});
    static const std::pair<const char*, ValueType> types[] = {
        {"u16", ValueType::u16}, {"i16", ValueType::i16}, {"u32", ValueType::u32}, {"i32", ValueType::i32},
        {"f32", ValueType::f32}, {"bits", ValueType::bits}, {"enum", ValueType::enumeration}};
    for (const auto& [n, t] : types) {
      if (type == n) e.type = t;
    }
    e.scale = r.get_or<double>("scale", 1.0);
    e.unit = r.get_or<std::string>("unit", "");
    e.update = r.get<std::string>("update");
    e.description = r.get<std::string>("description");
    e.wraps = r.get_or<bool>("wraps", false);
    std::string access = r.has("access") ? r.get_enum("access", {"R", "RW"}) : std::string("R");
    e.access = access == "RW" ? Access::read_write : Access::read_only;
    if (r.has("out_of_range")) {
      e.out_of_range = r.get_enum("out_of_range", {"invalid", "saturate"}) == "saturate" ? OutOfRange::saturate
                                                                                      : OutOfRange::invalid;
    }
    if (r.has("initial")) e.initial = r.get<double>("initial");
    if (e.type != ValueType::bits && e.type != ValueType::enumeration) {
      std::vector<double> range = r.get_doubles("range", 2);
      e.min = range[0];
      e.max = range[1];
    } else if (r.has("range")) {
      r.fail("range", "bit fields and enums take their range from their definitions");
    }
    if (r.has("bits")) {
      for (const auto& b : r.sequence("bits")) {
        b.reject_unknown_keys({"bit", "name", "description"});
        e.bits.push_back({static_cast<unsigned>(b.get<int>("bit", {.min = 0, .max = 1e6})), b.get<std::string>("name"), b.get<std::string>("description")});
      }
    }
    if (r.has("enum")) {
      for (const auto& v : r.sequence("enum")) {
        v.reject_unknown_keys({"value", "name", "description"});
        e.enum_values.push_back({static_cast<std::uint16_t>(v.get<int>("value", {.min = 0, .max = 65535})),
                                 v.get<std::string>("name"), v.get<std::string>("description")});
      }
    }
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace

RegisterMap::RegisterMap(std::vector<Entry> entries, std::uint16_t version, std::string title, std::string source)
    : entries_(std::move(entries)), version_(version), title_(std::move(title)), source_(std::move(source)) {
  constexpr std::uint32_t kBlockLimit = 65536;
  for (EntryId id = 0; id < entries_.size(); ++id) {
    Entry& e = entries_[id];
    validate_entry(source_, e, kBlockLimit);
    if (!by_name_.emplace(e.name, id).second) fail_entry(source_, e, "duplicate name");
    auto& owner = e.block == Block::input ? input_owner_ : holding_owner_;
    std::size_t end = std::size_t{e.address} + e.word_count();
    if (owner.size() < end) owner.resize(end, -1);
    for (std::size_t a = e.address; a < end; ++a) {
      if (owner[a] >= 0) {
        fail_entry(source_, e, "register " + std::to_string(a) + " overlaps entry '" + entries_[owner[a]].name + "'");
      }
      owner[a] = static_cast<std::int32_t>(id);
    }
  }
  input_size_ = static_cast<std::uint16_t>(input_owner_.size());
  holding_size_ = static_cast<std::uint16_t>(holding_owner_.size());
  if (input_size_ > 125) {
    throw config::ConfigError(source_, "input", "the input block has " + std::to_string(input_size_) +
                                                    " registers; one FC04 reads at most 125");
  }
  // Input registers without an entry are reserved: they read 0, so that one
  // FC04 still reads the whole block, and the generated map lists them.
}

std::optional<EntryId> RegisterMap::id(std::string_view name) const {
  auto it = by_name_.find(std::string(name));
  if (it == by_name_.end()) return std::nullopt;
  return it->second;
}

const Entry* RegisterMap::find(std::string_view name) const {
  auto i = id(name);
  return i ? &entries_[*i] : nullptr;
}

std::optional<EntryId> RegisterMap::id_at(Block b, std::uint16_t address) const {
  const auto& owner = b == Block::input ? input_owner_ : holding_owner_;
  if (address >= owner.size() || owner[address] < 0) return std::nullopt;
  return static_cast<EntryId>(owner[address]);
}

const Entry* RegisterMap::at(Block b, std::uint16_t address) const {
  auto i = id_at(b, address);
  return i ? &entries_[*i] : nullptr;
}

std::vector<EntryId> RegisterMap::block_entries(Block b) const {
  std::vector<EntryId> out;
  for (EntryId i = 0; i < entries_.size(); ++i) {
    if (entries_[i].block == b) out.push_back(i);
  }
  std::sort(out.begin(), out.end(), [&](EntryId x, EntryId y) { return entries_[x].address < entries_[y].address; });
  return out;
}

std::shared_ptr<const RegisterMap> parse_register_map(const config::YamlReader& root, MapLoadOptions options) {
  config::YamlReader m = root.child("register_map");
  m.reject_unknown_keys({"title", "version", "word_order", "input", "holding"});
  if (m.has("word_order")) m.get_enum("word_order", {"high_word_first"});
  auto version = static_cast<std::uint16_t>(m.get<int>("version", {.min = 0, .max = 65534}));
  std::string title = m.get_or<std::string>("title", "TDH Vision register map");
  std::vector<Entry> entries = parse_block(m, Block::input);
  std::vector<Entry> holding = parse_block(m, Block::holding);
  entries.insert(entries.end(), std::make_move_iterator(holding.begin()), std::make_move_iterator(holding.end()));
  auto map = std::make_shared<const RegisterMap>(std::move(entries), version, std::move(title), root.file());
  if (options.require_contract_names) {
    auto require = [&](std::string_view name, Block b) {
      const Entry* e = map->find(name);
      if (!e || e->block != b) {
        throw config::ConfigError(root.file(), "register_map." + std::string(to_string(b)),
                                  "missing entry '" + std::string(name) + "' that the box needs");
      }
    };
    for (auto n : names::input_names) require(n, Block::input);
    for (auto n : names::holding_names) require(n, Block::holding);
    const Entry* st = map->find(names::status);
    for (auto b : names::status_bits) {
      if (!st->bit_index(b)) {
        throw config::ConfigError(root.file(), "register_map.input entry 'status'",
                                  "missing bit '" + std::string(b) + "' that the box needs");
      }
    }
    for (auto n : {names::command, names::cmd_ack_command}) {
      if (map->find(n)->type != ValueType::enumeration) {
        throw config::ConfigError(root.file(), "entry '" + std::string(n) + "'", "must be an enum of commands");
      }
    }
  }
  // The box publishes map_version from its `initial`; a client compares it
  // with the `version` of its own copy, so the two must be one number.
  for (std::string_view n : {names::map_version, std::string_view("holding_map_version")}) {
    const Entry* e = map->find(n);
    if (e && (!e->initial || *e->initial != version)) {
      throw config::ConfigError(root.file(), "register_map entry '" + std::string(n) + "' initial",
                                "must equal register_map.version (" + std::to_string(version) + ")");
    }
  }
  return map;
}

std::shared_ptr<const RegisterMap> parse_register_map(const std::string& yaml_text, const std::string& name,
                                                      MapLoadOptions options) {
  return parse_register_map(config::YamlReader::load_string(yaml_text, name), options);
}

std::shared_ptr<const RegisterMap> load_register_map(const std::string& file, MapLoadOptions options) {
  return parse_register_map(config::YamlReader::load_file(file), options);
}

}  // namespace tdh::plc
