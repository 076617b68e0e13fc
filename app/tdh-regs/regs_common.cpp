#include "regs_common.hpp"

#include "subcommand.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/value_text.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>

namespace tdh::regs {

namespace fs = std::filesystem;

namespace {

std::string absolute_text(const std::string& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  return ec ? p : a.lexically_normal().string();
}

// "found", "not found", "not a file" for one candidate.
bool usable(const std::string& p, std::string& what) {
  std::error_code ec;
  const fs::file_status st = fs::status(p, ec);
  if (ec || !fs::exists(st)) {
    what = "not found";
    return false;
  }
  if (fs::is_directory(st)) {
    what = "a directory, not a file";
    return false;
  }
  what = "found";
  return true;
}

}  // namespace

MapChoice find_map(const std::string& given) {
  MapChoice c;
  std::string what;
  if (!given.empty()) {
    // An explicit --map is never replaced by another file.
    c.tried.push_back("--map " + given);
    c.path = given;
    c.origin = "--map";
    return c;
  }
  c.tried.push_back("--map: not given");
  const char* env = std::getenv(kMapEnv);
  if (env == nullptr || *env == '\0') {
    c.tried.push_back(std::string("$") + kMapEnv + ": not set");
  } else if (usable(env, what)) {
    c.tried.push_back(std::string("$") + kMapEnv + "=" + env + ": found");
    c.path = env;
    c.origin = std::string("$") + kMapEnv;
    return c;
  } else {
    c.tried.push_back(std::string("$") + kMapEnv + "=" + env + ": " + what);
    std::cerr << "tdh-regs: warning: $" << kMapEnv << "=" << env << ": " << what << "; looking further\n";
  }
  const std::string local = std::string("./") + kLocalMap;
  if (usable(kLocalMap, what)) {
    c.tried.push_back(local + " (" + absolute_text(kLocalMap) + "): found");
    c.path = kLocalMap;
    c.origin = local;
    return c;
  }
  c.tried.push_back(local + " (" + absolute_text(kLocalMap) + "): " + what);
  if (usable(kSystemMap, what)) {
    c.tried.push_back(std::string(kSystemMap) + ": found");
    c.path = kSystemMap;
    c.origin = "the installed package";
    return c;
  }
  c.tried.push_back(std::string(kSystemMap) + ": " + what);
  return c;
}

std::shared_ptr<const plc::RegisterMap> load_map(const std::string& given, bool verbose, const std::string& tool) {
  const MapChoice c = find_map(given);
  if (c.path.empty()) {
    std::cerr << tool << ": no register map found. Looked at, in this order:\n";
    for (const std::string& t : c.tried) std::cerr << "  " << t << "\n";
    std::cerr << "Give one with --map FILE or " << kMapEnv << "=FILE.\n";
    return nullptr;
  }
  try {
    auto map = plc::load_register_map(c.path);
    if (verbose) {
      std::cerr << tool << ": register map " << absolute_text(c.path) << " (version " << map->version() << ", from "
                << c.origin << ")\n";
    }
    return map;
  } catch (const std::exception& e) {
    std::cerr << tool << ": " << e.what() << (c.origin == "--map" ? "" : " (found through " + c.origin + ")") << "\n";
    return nullptr;
  }
}

void add_map_option(CLI::App& sub, LinkOptions& o) {
  sub.add_option("--map", o.map_file,
                 "Register map YAML (default: $TDH_REGISTER_MAP, ./config/register_map.yaml, "
                 "/etc/tdh-vision/register_map.yaml, the first that exists)");
  sub.add_flag("--verbose,-v", o.verbose, "Say which register map file is used");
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
  return load_map(o.map_file, o.verbose, "tdh-regs");
}

std::string peer_text(const LinkOptions& o) {
  if (!o.rtu.empty()) return o.rtu;
  return o.tcp.empty() ? "127.0.0.1:1502" : o.tcp;
}

std::string MapVersionCheck::warning(const std::string& peer, const std::string& map_file) const {
  if (match()) return "";
  std::string w = "warning: ";
  if (!read_ok) {
    w += "could not read map_version from " + peer + " (" + error + ")";
  } else if (!valid) {
    w += peer + " publishes no valid map_version";
  } else {
    w += peer + " serves register map version " + std::to_string(box) + ", but the local map " + map_file +
         " is version " + std::to_string(local);
  }
  return w + ": names, addresses and scales may not be what the box uses, so values may be decoded wrongly and "
             "writes are refused (--force writes anyway). Use the box's own map (/etc/tdh-vision/register_map.yaml "
             "on the box).";
}

MapVersionCheck check_map_version(drivers::modbus::Client& c, const plc::RegisterMap& map) {
  MapVersionCheck v;
  v.local = map.version();
  const plc::Entry* e = map.find(plc::names::map_version);
  if (e == nullptr || e->block != plc::Block::input) return v;
  v.checked = true;
  std::uint16_t w = 0;
  const drivers::modbus::Status st = c.read_input(e->address, std::span<std::uint16_t>(&w, 1));
  if (!st.ok()) {
    v.error = st.message;
    return v;
  }
  v.read_ok = true;
  const plc::Decoded d = plc::decode(*e, std::span<const std::uint16_t>(&w, 1));
  v.valid = d.valid();
  v.box = w;
  return v;
}

std::optional<Connection> open_connection(const LinkOptions& o, const plc::RegisterMap& map, std::string& error) {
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
      error = peer_text(o) + ": " + st.message;
      return std::nullopt;
    }
    Connection conn{std::move(*c), {}};
    conn.version = check_map_version(conn.client, map);
    return conn;
  } catch (const std::exception& e) {
    error = e.what();
    return std::nullopt;
  }
}

std::optional<Connection> connect_or_report(const LinkOptions& o, const plc::RegisterMap& map) {
  std::string error;
  auto conn = open_connection(o, map, error);
  if (!conn) {
    std::cerr << "tdh-regs: " << error << "\n";
  } else if (!conn->version.match()) {
    std::cerr << "tdh-regs: " << conn->version.warning(peer_text(o), map.source()) << "\n";
  }
  return conn;
}

drivers::modbus::Status read_block(drivers::modbus::Client& c, const plc::RegisterMap& map, plc::Block b,
                                   std::vector<std::uint16_t>& words) {
  words.assign(map.block_size(b), 0);
  if (words.empty()) return {};
  return b == plc::Block::input ? c.read_input(0, words) : c.read_holding(0, words);
}

plc::Decoded decode_in(const plc::Entry& e, const std::vector<std::uint16_t>& block_words) {
  return plc::decode(e, std::span<const std::uint16_t>(block_words).subspan(e.address, e.word_count()));
}

std::string raw_text(const plc::Entry& e, const plc::Decoded& d) {
  char buf[24];
  std::snprintf(buf, sizeof buf, e.is_32bit() ? "0x%08X" : "0x%04X", d.code);
  return buf;
}

nlohmann::json number_json(const plc::Entry& e, const plc::Decoded& d) {
  const double v = plc::value_number(e, d);
  if (std::isnan(v)) return nullptr;
  if (plc::integral_values(e)) return static_cast<std::int64_t>(v);
  return v;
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
  j["value"] = number_json(e, d);
  j["text"] = plc::value_text(e, d);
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

bool stdout_is_tty() { return ::isatty(STDOUT_FILENO) == 1; }

}  // namespace tdh::regs
