#include "tdh/plc/can_map.hpp"

#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

namespace tdh::plc {

std::string_view to_string(ByteOrder b) { return b == ByteOrder::intel ? "intel" : "motorola"; }
std::string_view to_string(CanDirection d) { return d == CanDirection::tx ? "tx" : "rx"; }

namespace {

// Eight payload bytes: DBC bit n is bit (n % 8) of byte (n / 8).
constexpr unsigned kPayloadBits = 64;
constexpr unsigned kMaxSignalLength = 32;

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

[[noreturn]] void fail_frame(const std::string& source, const CanFrameDef& f, const std::string& what) {
  throw config::ConfigError(source, "can frame '" + f.name + "'", what);
}

[[noreturn]] void fail_signal(const std::string& source, const CanFrameDef& f, const CanSignal& s,
                              const std::string& what) {
  throw config::ConfigError(source, "can frame '" + f.name + "' signal '" + s.name + "'", what);
}

std::uint64_t ones(unsigned n) { return n >= 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << n) - 1); }

// What a signal carries follows from its entry alone.
SignalKind kind_of(const Entry& e) {
  if (e.wraps) return SignalKind::counter;
  if (e.type == ValueType::bits || e.type == ValueType::enumeration) return SignalKind::code;
  return SignalKind::scaled;
}

// Fills the derived fields of one signal and checks it on its own.
void derive_signal(const std::string& source, const CanFrameDef& f, CanSignal& s, const RegisterMap& regs) {
  if (s.entry >= regs.entries().size() || regs.entry(s.entry).name != s.name) {
    fail_signal(source, f, s, "does not refer to the register-map entry of that name");
  }
  const Entry& e = regs.entry(s.entry);
  s.register_entry = &e;
  s.kind = kind_of(e);
  if (s.length < 1 || s.length > kMaxSignalLength) {
    fail_signal(source, f, s, "length " + std::to_string(s.length) + " outside 1.." + std::to_string(kMaxSignalLength));
  }
  if (s.start_bit >= kPayloadBits) {
    fail_signal(source, f, s, "start_bit " + std::to_string(s.start_bit) + " outside the 8-byte payload (0..63)");
  }
  s.value_mask = ones(s.length);
  if (s.byte_order == ByteOrder::intel) {
    if (s.start_bit + s.length > kPayloadBits) {
      fail_signal(source, f, s, "intel signal at bit " + std::to_string(s.start_bit) + " with length " +
                                    std::to_string(s.length) + " runs past byte 7");
    }
    s.shift = s.start_bit;
    s.payload_mask = s.value_mask << s.shift;
  } else {
    // start_bit names the MSB; in the big-endian 64-bit word byte b holds
    // bits (7 - b) * 8 .. (7 - b) * 8 + 7.
    const int msb = static_cast<int>((7 - s.start_bit / 8) * 8 + s.start_bit % 8);
    const int lsb = msb - static_cast<int>(s.length) + 1;
    if (lsb < 0) {
      fail_signal(source, f, s, "motorola signal with MSB at bit " + std::to_string(s.start_bit) + " and length " +
                                    std::to_string(s.length) + " runs past byte 7");
    }
    s.shift = static_cast<unsigned>(lsb);
    s.payload_mask = __builtin_bswap64(s.value_mask << s.shift);
  }
  const std::uint64_t dlc_mask = ones(f.dlc * 8u);
  if ((s.payload_mask & ~dlc_mask) != 0) {
    fail_signal(source, f, s, "lies beyond the frame's DLC of " + std::to_string(f.dlc) + " bytes");
  }

  // The raw codes the length can hold, and the one reserved as invalid.
  const std::int64_t lo = s.is_signed ? -static_cast<std::int64_t>(std::uint64_t{1} << (s.length - 1)) : 0;
  const std::int64_t hi = s.is_signed ? static_cast<std::int64_t>((std::uint64_t{1} << (s.length - 1)) - 1)
                                      : static_cast<std::int64_t>(s.value_mask);
  const std::string width = std::to_string(s.length) + "-bit " + (s.is_signed ? "signed" : "unsigned");
  switch (s.kind) {
    case SignalKind::counter:
      if (s.is_signed) fail_signal(source, f, s, "a counter signal must be unsigned");
      if (f.direction == CanDirection::rx && s.length != e.word_count() * 16) {
        // A truncated counter written into the image would jump on every wrap.
        fail_signal(source, f, s, "an rx counter must carry the whole " + std::to_string(e.word_count() * 16) + "-bit counter");
      }
      s.raw_min = 0;
      s.raw_max = hi;
      s.invalid_raw.reset();
      return;
    case SignalKind::code: {
      if (s.is_signed) fail_signal(source, f, s, "a bit-field or enum signal must be unsigned");
      std::int64_t top = 0;
      for (const BitDef& b : e.bits) top = std::max<std::int64_t>(top, (std::int64_t{1} << (b.bit + 1)) - 1);
      for (const EnumValue& v : e.enum_values) top = std::max<std::int64_t>(top, v.value);
      // Enums reserve the all-ones code as invalid, like 0xFFFF in the registers.
      const bool has_invalid = e.type == ValueType::enumeration;
      const std::int64_t limit = has_invalid ? hi - 1 : hi;
      if (top > limit) {
        fail_signal(source, f, s, width + " cannot hold code " + std::to_string(top) +
                                      (has_invalid ? " (" + std::to_string(hi) + " is the invalid code)" : ""));
      }
      s.raw_min = 0;
      s.raw_max = top;
      if (has_invalid) {
        s.invalid_raw = s.value_mask;
      } else {
        s.invalid_raw.reset();
      }
      return;
    }
    case SignalKind::scaled: break;
  }
  if (!(s.scale > 0.0) || !std::isfinite(s.scale)) fail_signal(source, f, s, "scale must be a positive number");
  if (!std::isfinite(s.offset)) fail_signal(source, f, s, "offset must be finite");
  if (!(s.min <= s.max)) fail_signal(source, f, s, "range [" + fmt(s.min) + ", " + fmt(s.max) + "] is empty");
  if (s.min < e.min - 1e-12 || s.max > e.max + 1e-12) {
    fail_signal(source, f, s, "range [" + fmt(s.min) + ", " + fmt(s.max) + "] lies outside entry range [" +
                                  fmt(e.min) + ", " + fmt(e.max) + "]");
  }
  s.raw_min = std::llround((s.min - s.offset) / s.scale);
  s.raw_max = std::llround((s.max - s.offset) / s.scale);
  // Signed signals reserve the most negative code, unsigned ones all ones.
  const std::int64_t usable_lo = s.is_signed ? lo + 1 : lo;
  const std::int64_t usable_hi = s.is_signed ? hi : hi - 1;
  if (s.raw_min < usable_lo || s.raw_max > usable_hi) {
    fail_signal(source, f, s, "range [" + fmt(s.min) + ", " + fmt(s.max) + "] " + s.unit + " at scale " + fmt(s.scale) +
                                  " offset " + fmt(s.offset) + " needs raw " + std::to_string(s.raw_min) + ".." +
                                  std::to_string(s.raw_max) + ", which " + width + " cannot hold (usable " +
                                  std::to_string(usable_lo) + ".." + std::to_string(usable_hi) + ", " +
                                  std::to_string(s.is_signed ? lo : hi) + " is the invalid code)");
  }
  s.invalid_raw = static_cast<std::uint64_t>(s.is_signed ? lo : hi) & s.value_mask;
}

void validate(const std::string& source, std::vector<CanFrameDef>& frames, const RegisterMap& regs) {
  std::set<std::string> names;
  std::set<std::pair<bool, std::uint32_t>> ids;
  for (CanFrameDef& f : frames) {
    if (f.name.empty()) fail_frame(source, f, "empty frame name");
    for (char c : f.name) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) {
        fail_frame(source, f, "name must use letters, digits and '_' only (it becomes a DBC message name)");
      }
    }
    if (!names.insert(f.name).second) fail_frame(source, f, "frame name defined twice");
    const std::uint32_t id_limit = f.extended ? 0x1FFFFFFFu : 0x7FFu;
    if (f.id > id_limit) {
      std::ostringstream os;
      os << "ID 0x" << std::hex << std::uppercase << f.id << " does not fit " << (f.extended ? "29" : "11") << " bits";
      fail_frame(source, f, os.str());
    }
    if (!ids.insert({f.extended, f.id}).second) {
      std::ostringstream os;
      os << "ID 0x" << std::hex << std::uppercase << f.id << " is used by another frame";
      fail_frame(source, f, os.str());
    }
    if (f.dlc < 1 || f.dlc > 8) fail_frame(source, f, "dlc " + std::to_string(f.dlc) + " outside 1..8");
    if (f.direction == CanDirection::tx && !(f.period_s > 0.0)) fail_frame(source, f, "a tx frame needs a period");
    if (f.direction == CanDirection::rx && !f.send_on_change.empty()) {
      fail_frame(source, f, "send_on_change applies to tx frames only");
    }
    if (f.signals.empty()) fail_frame(source, f, "no signals");
    std::uint64_t used = 0;
    std::set<std::string> signal_names;
    for (CanSignal& s : f.signals) {
      if (!signal_names.insert(s.name).second) fail_signal(source, f, s, "signal defined twice in the frame");
      derive_signal(source, f, s, regs);
      if ((used & s.payload_mask) != 0) {
        for (const CanSignal& other : f.signals) {
          if (&other == &s) break;
          if ((other.payload_mask & s.payload_mask) != 0) {
            fail_signal(source, f, s, "overlaps signal '" + other.name + "'");
          }
        }
      }
      used |= s.payload_mask;
    }
  }
}

std::uint32_t parse_id(const config::YamlReader& r) {
  const std::string text = r.get<std::string>("id");
  char* end = nullptr;
  errno = 0;
  const unsigned long v = std::strtoul(text.c_str(), &end, 0);
  if (text.empty() || *end != '\0' || errno != 0 || v > 0x1FFFFFFFul) {
    r.fail("id", "expected an 11- or 29-bit identifier such as 0x180, got '" + text + "'");
  }
  return static_cast<std::uint32_t>(v);
}

CanSignal parse_signal(const config::YamlReader& r, const CanFrameDef& f, const RegisterMap& regs,
                       const std::string& source) {
  r.reject_unknown_keys({"name", "start_bit", "length", "byte_order", "signed", "scale", "offset", "unit", "range",
                         "description"});
  CanSignal s;
  s.name = r.get<std::string>("name");
  const std::optional<EntryId> id = regs.id(s.name);
  if (!id) fail_signal(source, f, s, "no register-map entry of that name (CAN signals share the Modbus names)");
  s.entry = *id;
  s.register_entry = &regs.entry(*id);
  const Entry& e = regs.entry(*id);
  if (f.direction == CanDirection::tx && e.block != Block::input) {
    fail_signal(source, f, s, "a tx (vision -> PLC) frame can only carry input entries; this is a holding entry");
  }
  if (f.direction == CanDirection::rx && !(e.block == Block::holding && e.writable())) {
    fail_signal(source, f, s, "an rx (PLC -> vision) frame can only carry writable holding entries");
  }
  s.kind = kind_of(e);
  s.start_bit = r.get<unsigned>("start_bit", {0, 63});
  s.length = r.get<unsigned>("length", {1, 64});
  s.byte_order = r.has("byte_order") && r.get_enum("byte_order", {"intel", "motorola"}) == "motorola"
                     ? ByteOrder::motorola
                     : ByteOrder::intel;
  const bool default_signed = e.type == ValueType::i16 || e.type == ValueType::i32 || e.min < 0.0;
  s.is_signed = r.get_or<bool>("signed", s.kind == SignalKind::scaled && default_signed);
  if (s.kind == SignalKind::scaled) {
    s.scale = r.get_or<double>("scale", e.scale);
    s.offset = r.get_or<double>("offset", 0.0);
    if (r.has("range")) {
      const std::vector<double> range = r.get_doubles("range", 2);
      s.min = range[0];
      s.max = range[1];
    } else {
      s.min = e.min;
      s.max = e.max;
    }
  } else {
    for (const char* k : {"scale", "offset", "range"}) {
      if (r.has(k)) fail_signal(source, f, s, std::string("'") + k + "' does not apply to a counter, bit field or enum");
    }
    s.scale = e.scale;
  }
  s.unit = r.get_or<std::string>("unit", e.unit);
  if (s.unit != e.unit) {
    fail_signal(source, f, s, "unit '" + s.unit + "' differs from the entry's '" + e.unit + "'");
  }
  s.description = r.get_or<std::string>("description", e.description);
  return s;
}

}  // namespace

CanMap::CanMap(std::shared_ptr<const RegisterMap> registers, std::vector<CanFrameDef> frames, std::uint32_t bitrate,
               std::string source)
    : registers_(std::move(registers)), frames_(std::move(frames)), bitrate_(bitrate), source_(std::move(source)) {
  validate(source_, frames_, *registers_);
}

const CanFrameDef* CanMap::find(std::string_view frame_name) const {
  for (const CanFrameDef& f : frames_) {
    if (f.name == frame_name) return &f;
  }
  return nullptr;
}

const CanFrameDef* CanMap::find_id(std::uint32_t id, bool extended) const {
  for (const CanFrameDef& f : frames_) {
    if (f.id == id && f.extended == extended) return &f;
  }
  return nullptr;
}

std::shared_ptr<const CanMap> parse_can_map(const config::YamlReader& root,
                                            std::shared_ptr<const RegisterMap> registers) {
  const config::YamlReader can = root.child("can");
  can.reject_unknown_keys({"bitrate", "frames"});
  const auto bitrate = can.get<unsigned>("bitrate", {10000, 1000000});
  std::vector<CanFrameDef> frames;
  for (const config::YamlReader& fr : can.sequence("frames")) {
    fr.reject_unknown_keys({"name", "id", "extended", "direction", "dlc", "period_ms", "send_on_change", "description",
                            "signals"});
    CanFrameDef f;
    f.name = fr.get<std::string>("name");
    f.id = parse_id(fr);
    f.extended = fr.get_or<bool>("extended", false);
    f.direction = fr.get_enum("direction", {"tx", "rx"}) == "rx" ? CanDirection::rx : CanDirection::tx;
    f.dlc = static_cast<std::uint8_t>(fr.get<unsigned>("dlc", {1, 8}));
    f.period_s = fr.get_or<double>("period_ms", 0.0, {0.0, 60000.0}) / 1000.0;
    f.description = fr.get_or<std::string>("description", "");
    if (fr.has("send_on_change")) {
      const YAML::Node list = fr.node()["send_on_change"];
      if (!list.IsSequence()) fr.fail("send_on_change", "expected a list of entry names");
      for (const YAML::Node& n : list) {
        // Each item a name: a map or a list there is an error, not an escape.
        if (!n.IsScalar()) fr.fail("send_on_change", "expected a list of entry names, found an item that is not a name");
        const std::string name = n.as<std::string>();
        const std::optional<EntryId> id = registers->id(name);
        if (!id) fail_frame(root.file(), f, "send_on_change names '" + name + "', which is no register-map entry");
        f.send_on_change.push_back(*id);
      }
    }
    for (const config::YamlReader& sr : fr.sequence("signals")) {
      f.signals.push_back(parse_signal(sr, f, *registers, root.file()));
    }
    frames.push_back(std::move(f));
  }
  return std::make_shared<const CanMap>(std::move(registers), std::move(frames), bitrate, root.file());
}

std::shared_ptr<const CanMap> parse_can_map(const std::string& yaml_text, const std::string& name,
                                            std::shared_ptr<const RegisterMap> registers) {
  return parse_can_map(config::YamlReader::load_string(yaml_text, name), std::move(registers));
}

std::shared_ptr<const CanMap> load_can_map(const std::string& file, std::shared_ptr<const RegisterMap> registers) {
  return parse_can_map(config::YamlReader::load_file(file), std::move(registers));
}

}  // namespace tdh::plc
