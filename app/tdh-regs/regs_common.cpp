#include "regs_common.hpp"

#include "subcommand.hpp"
#include "tdh/plc/docgen.hpp"

#include <cstdio>
#include <exception>
#include <iostream>

namespace tdh::regs {

void add_map_option(CLI::App& sub, LinkOptions& o) {
  sub.add_option("--map", o.map_file, "Register map YAML")->capture_default_str();
}

void add_link_options(CLI::App& sub, LinkOptions& o, bool with_json) {
  add_map_option(sub, o);
  auto* tcp = sub.add_option("--tcp", o.tcp, "Modbus TCP server HOST:PORT (default 127.0.0.1:1502)");
  auto* rtu = sub.add_option("--rtu", o.rtu, "Modbus RTU serial device");
  tcp->excludes(rtu);
  sub.add_option("--baud", o.baud, "RTU baud rate")->capture_default_str();
  sub.add_option("--parity", o.parity, "RTU parity N, E or O")->check(CLI::IsMember({"N", "E", "O"}))->capture_default_str();
  sub.add_option("--stop-bits", o.stop_bits, "RTU stop bits")->check(CLI::Range(1, 2))->capture_default_str();
  sub.add_option("--unit", o.unit_id, "Modbus unit id")->check(CLI::Range(0, 247))->capture_default_str();
  sub.add_option("--timeout", o.timeout_s, "Response timeout in seconds")->check(CLI::Range(0.01, 60.0))->capture_default_str();
  if (with_json) sub.add_flag("--json", o.json, "Print JSON instead of a table");
}

std::shared_ptr<const plc::RegisterMap> load_map_or_report(const LinkOptions& o) {
  try {
    return plc::load_register_map(o.map_file);
  } catch (const std::exception& e) {
    std::cerr << "tdh-regs: " << e.what() << "\n";
    return nullptr;
  }
}

std::optional<drivers::modbus::Client> connect_or_report(const LinkOptions& o) {
  try {
    std::optional<drivers::modbus::Client> c;
    if (!o.rtu.empty()) {
      c.emplace(drivers::modbus::Client::rtu({o.rtu, o.baud, o.parity[0], 8, o.stop_bits}, o.unit_id));
    } else {
      std::string host = "127.0.0.1";
      int port = 1502;
      if (!o.tcp.empty()) {
        auto colon = o.tcp.rfind(':');
        host = o.tcp.substr(0, colon);
        if (colon != std::string::npos) port = std::stoi(o.tcp.substr(colon + 1));
      }
      c.emplace(drivers::modbus::Client::tcp(host, static_cast<std::uint16_t>(port), o.unit_id));
    }
    c->set_response_timeout(o.timeout_s);
    if (auto st = c->connect(); !st.ok()) {
      std::cerr << "tdh-regs: " << (o.rtu.empty() ? (o.tcp.empty() ? "127.0.0.1:1502" : o.tcp) : o.rtu) << ": "
                << st.message << "\n";
      return std::nullopt;
    }
    return c;
  } catch (const std::exception& e) {
    std::cerr << "tdh-regs: " << e.what() << "\n";
    return std::nullopt;
  }
}

drivers::modbus::Status read_block(drivers::modbus::Client& c, const plc::RegisterMap& map, plc::Block b,
                                   std::vector<std::uint16_t>& words) {
  words.assign(map.block_size(b), 0);
  if (words.empty()) return {};
  return b == plc::Block::input ? c.read_input(0, words) : c.read_holding(0, words);
}

std::string value_text(const plc::Entry& e, const plc::Decoded& d) {
  if (e.type == plc::ValueType::bits) {
    std::string out;
    for (const auto& b : e.bits) {
      if ((d.code >> b.bit) & 1u) out += (out.empty() ? "" : ",") + b.name;
    }
    return out.empty() ? "-" : out;
  }
  if (!d.valid()) return "INVALID(" + std::string(plc::to_string(d.status)) + ")";
  if (e.type == plc::ValueType::enumeration) {
    const auto* v = e.enum_by_value(static_cast<std::uint16_t>(d.code));
    return v ? v->name : "?";
  }
  return plc::format_number(d.value);
}

std::string raw_text(const plc::Entry& e, const plc::Decoded& d) {
  char buf[24];
  std::snprintf(buf, sizeof buf, e.is_32bit() ? "0x%08X" : "0x%04X", d.code);
  return buf;
}

nlohmann::json value_json(const plc::Entry& e, const plc::Decoded& d) {
  nlohmann::json j;
  j["name"] = e.name;
  j["block"] = std::string(plc::to_string(e.block));
  j["address"] = e.address;
  j["reference"] = plc::modicon_reference(e.block, e.address);
  j["type"] = std::string(plc::to_string(e.type));
  j["unit"] = e.unit;
  j["raw"] = d.code;
  j["valid"] = d.valid();
  j["status"] = std::string(plc::to_string(d.status));
  j["value"] = d.valid() || e.type == plc::ValueType::bits ? nlohmann::json(d.value) : nlohmann::json(nullptr);
  if (e.type == plc::ValueType::bits) {
    nlohmann::json bits = nlohmann::json::object();
    for (const auto& b : e.bits) bits[b.name] = ((d.code >> b.bit) & 1u) != 0;
    j["bits"] = bits;
  }
  if (e.type == plc::ValueType::enumeration) {
    const auto* v = e.enum_by_value(static_cast<std::uint16_t>(d.code));
    j["enum"] = v ? nlohmann::json(v->name) : nlohmann::json(nullptr);
  }
  return j;
}

const plc::Entry* resolve(const plc::RegisterMap& map, const std::string& token) {
  if (const plc::Entry* e = map.find(token)) return e;
  try {
    std::size_t used = 0;
    if (!token.empty() && (token[0] == 'h' || token[0] == 'H')) {
      long a = std::stol(token.substr(1), &used);
      if (used + 1 != token.size() || a < 0 || a > 65535) return nullptr;
      return map.at(plc::Block::holding, static_cast<std::uint16_t>(a));
    }
    long a = std::stol(token, &used);
    if (used != token.size() || a < 0) return nullptr;
    if (a >= 400001 && a <= 465536) return map.at(plc::Block::holding, static_cast<std::uint16_t>(a - 400001));
    if (a >= 300001 && a <= 365536) return map.at(plc::Block::input, static_cast<std::uint16_t>(a - 300001));
    if (a <= 65535) return map.at(plc::Block::input, static_cast<std::uint16_t>(a));
  } catch (const std::exception&) {
  }
  return nullptr;
}

}  // namespace tdh::regs
