#include "tdh/plc/can_docs.hpp"

#include "tdh/plc/can_codec.hpp"

#include <charconv>
#include <cstdio>
#include <sstream>

namespace tdh::plc {

std::string format_dbc_number(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed);
  std::string s(buf, r.ptr);
  return s == "-0" ? "0" : s;
}

std::string format_can_id(std::uint32_t id) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%X", id);
  return buf;
}

namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') {
      out += "'";
    } else if (c == '\n') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// DBC stores 29-bit identifiers with bit 31 set.
std::uint32_t dbc_id(const CanFrameDef& f) { return f.extended ? (f.id | 0x80000000u) : f.id; }

double dbc_scale(const CanSignal& s) { return s.kind == SignalKind::scaled ? s.scale : s.register_entry->scale; }

std::string period_text(const CanFrameDef& f) {
  if (f.period_s <= 0.0) return "on event";
  return format_dbc_number(f.period_s * 1000.0) + " ms";
}

std::string invalid_text(const CanSignal& s) {
  if (!s.invalid_raw) return "none";
  return std::to_string(raw_as_integer(s, *s.invalid_raw));
}

}  // namespace

std::string generate_dbc(const CanMap& map) {
  std::ostringstream o;
  o << "VERSION \"TDH Vision register map " << map.registers().version() << "\"\n\n\n";
  o << "NS_ :\n\tNS_DESC_\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n\n";
  o << "BS_:\n\n";
  o << "BU_: " << kDbcVisionNode << " " << kDbcPlcNode << "\n\n\n";
  for (const CanFrameDef& f : map.frames()) {
    const bool tx = f.direction == CanDirection::tx;
    o << "BO_ " << dbc_id(f) << " " << f.name << ": " << unsigned{f.dlc} << " " << (tx ? kDbcVisionNode : kDbcPlcNode)
      << "\n";
    for (const CanSignal& s : f.signals) {
      const double scale = dbc_scale(s);
      const double lo = s.kind == SignalKind::scaled ? s.min : static_cast<double>(s.raw_min) * scale;
      const double hi = s.kind == SignalKind::scaled ? s.max : static_cast<double>(s.raw_max) * scale;
      o << " SG_ " << s.name << " : " << s.start_bit << "|" << s.length << "@"
        << (s.byte_order == ByteOrder::intel ? "1" : "0") << (s.is_signed ? "-" : "+") << " ("
        << format_dbc_number(scale) << "," << format_dbc_number(s.offset) << ") [" << format_dbc_number(lo) << "|"
        << format_dbc_number(hi) << "] " << quoted(s.unit) << " " << (tx ? kDbcPlcNode : kDbcVisionNode) << "\n";
    }
    o << "\n";
  }
  o << "\n";
  o << "CM_ \"Generated from the can section of config/register_map.yaml (tdh-regs can dbc); do not edit. "
       "Signals share names, units and ranges with the Modbus register map. Scaled and enum signals reserve an "
       "invalid raw code (unsigned: all ones, signed: most negative), sent when the value is unknown and refused "
       "when received.\";\n";
  o << "CM_ BU_ " << kDbcVisionNode << " \"TDH Vision stereo vision box\";\n";
  o << "CM_ BU_ " << kDbcPlcNode << " \"Robot PLC\";\n";
  for (const CanFrameDef& f : map.frames()) {
    std::string text = f.description;
    if (!f.send_on_change.empty()) {
      text += " Also sent at once when ";
      for (std::size_t i = 0; i < f.send_on_change.size(); ++i) {
        if (i) text += ", ";
        text += map.registers().entry(f.send_on_change[i]).name;
      }
      text += " changes.";
    }
    o << "CM_ BO_ " << dbc_id(f) << " " << quoted(text) << ";\n";
    for (const CanSignal& s : f.signals) {
      std::string st = s.description;
      if (s.invalid_raw) st += " Invalid raw code: " + std::to_string(raw_as_integer(s, *s.invalid_raw)) + ".";
      o << "CM_ SG_ " << dbc_id(f) << " " << s.name << " " << quoted(st) << ";\n";
    }
  }
  o << "BA_DEF_ \"BusType\" STRING ;\n";
  o << "BA_DEF_ \"Baudrate\" INT 10000 1000000;\n";
  o << "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 60000;\n";
  o << "BA_DEF_DEF_ \"BusType\" \"CAN\";\n";
  o << "BA_DEF_DEF_ \"Baudrate\" " << map.bitrate() << ";\n";
  o << "BA_DEF_DEF_ \"GenMsgCycleTime\" 0;\n";
  o << "BA_ \"BusType\" \"CAN\";\n";
  o << "BA_ \"Baudrate\" " << map.bitrate() << ";\n";
  for (const CanFrameDef& f : map.frames()) {
    if (f.period_s > 0.0) {
      o << "BA_ \"GenMsgCycleTime\" BO_ " << dbc_id(f) << " " << format_dbc_number(f.period_s * 1000.0) << ";\n";
    }
  }
  for (const CanFrameDef& f : map.frames()) {
    for (const CanSignal& s : f.signals) {
      const Entry& e = *s.register_entry;
      if (e.enum_values.empty()) continue;
      o << "VAL_ " << dbc_id(f) << " " << s.name;
      for (const EnumValue& v : e.enum_values) o << " " << v.value << " " << quoted(v.name);
      o << " ;\n";
    }
  }
  return o.str();
}

std::string generate_can_markdown(const CanMap& map) {
  std::ostringstream o;
  o << "# TDH Vision CAN map\n\n";
  o << "Generated from the `can` section of `config/register_map.yaml` by `tdh-regs can docs`; do not edit.\n";
  o << "The same contract as a DBC file: `docs/register_map.dbc`.\n\n";
  o << "- Bit rate " << map.bitrate() << " bit/s, classic CAN, 11-bit identifiers unless marked extended.\n";
  o << "- Signals carry the register-map entries of the same name (`docs/register_map.md`): same SI unit, a range "
       "inside the entry's range, value = raw * scale + offset.\n";
  o << "- Bit numbers follow the DBC convention: bit n is bit n % 8 of byte n / 8 (bit 0 = LSB). Intel signals start "
       "at their LSB, Motorola signals at their MSB.\n";
  o << "- Scaled and enum signals reserve an invalid raw code (unsigned: all ones; signed: the most negative value). "
       "The box sends it while a value is unknown; a PLC frame carrying it, or any value outside its range, is refused "
       "whole, exactly like a Modbus write with exception 03.\n";
  o << "- Counters (result_counter, heartbeats, sequence numbers) carry the low bits of the register counter and "
       "wrap.\n";
  o << "- tx = vision to PLC, rx = PLC to vision. The box sends every tx frame at its period, and at once when an "
       "entry listed under \"also on change\" changes (a new result, a command acknowledgement).\n\n";
  o << "## Frames\n\n";
  o << "| frame | ID | direction | DLC | period | also on change | description |\n";
  o << "|---|---|---|---|---|---|---|\n";
  for (const CanFrameDef& f : map.frames()) {
    std::string changes;
    for (std::size_t i = 0; i < f.send_on_change.size(); ++i) {
      if (i) changes += ", ";
      changes += map.registers().entry(f.send_on_change[i]).name;
    }
    o << "| `" << f.name << "` | " << format_can_id(f.id) << (f.extended ? " (29-bit)" : "") << " | "
      << to_string(f.direction) << " | " << unsigned{f.dlc} << " | " << period_text(f) << " | "
      << (changes.empty() ? "-" : changes) << " | " << f.description << " |\n";
  }
  for (const CanFrameDef& f : map.frames()) {
    o << "\n## " << f.name << " (" << format_can_id(f.id) << ", " << to_string(f.direction) << ")\n\n";
    o << "| signal | start bit | length | byte order | signed | scale | offset | unit | range | invalid raw |\n";
    o << "|---|---|---|---|---|---|---|---|---|---|\n";
    for (const CanSignal& s : f.signals) {
      const double scale = dbc_scale(s);
      std::string range;
      if (s.kind == SignalKind::scaled) {
        range = format_dbc_number(s.min) + " .. " + format_dbc_number(s.max);
      } else if (s.kind == SignalKind::counter) {
        range = "0 .. " + std::to_string(s.raw_max) + " (wraps)";
      } else {
        range = s.register_entry->type == ValueType::bits ? "bit field" : "enum";
      }
      o << "| `" << s.name << "` | " << s.start_bit << " | " << s.length << " | " << to_string(s.byte_order) << " | "
        << (s.is_signed ? "yes" : "no") << " | " << format_dbc_number(scale) << " | " << format_dbc_number(s.offset) << " | "
        << (s.unit.empty() ? "-" : s.unit) << " | " << range << " | " << invalid_text(s) << " |\n";
    }
  }
  return o.str();
}

}  // namespace tdh::plc
