#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/modbus/server.hpp"

#include <stdexcept>

namespace tdh::drivers::modbus {

namespace {

// A list of addresses and CIDR blocks; absent: nullopt (every client).
std::optional<ClientList> client_list(const config::YamlReader& s, const std::string& key) {
  if (!s.has(key)) return std::nullopt;
  const YAML::Node n = s.node()[key];
  if (!n.IsSequence()) {
    s.fail(key, "expected a list of IPv4 addresses or a.b.c.d/n blocks, e.g. [10.20.0.5, 10.20.1.0/24]");
  }
  std::vector<std::string> entries;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string item = key + "[" + std::to_string(i) + "]";
    if (!n[i].IsScalar()) s.fail(item, "expected an IPv4 address or an a.b.c.d/n block");
    entries.push_back(n[i].as<std::string>());
    try {
      parse_address_block(entries.back());
    } catch (const std::invalid_argument& e) {
      s.fail(item, e.what());
    }
  }
  return ClientList::parse(entries);
}

}  // namespace

TcpServerConfig load_tcp_server_config(const config::YamlReader& s) {
  s.reject_unknown_keys({"enabled", "bind", "port", "max_clients", "max_clients_per_address", "write_clients",
                         "read_clients", "idle_timeout_s", "frame_timeout_s"});
  TcpServerConfig c;
  c.enabled = s.get_or<bool>("enabled", c.enabled);
  c.bind = s.get_or<std::string>("bind", c.bind);
  c.port = static_cast<std::uint16_t>(s.get_or<int>("port", c.port, {.min = 1, .max = 65535}));
  c.max_clients = s.get_or<int>("max_clients", c.max_clients, {.min = 1, .max = 256});
  c.max_clients_per_address =
      s.get_or<int>("max_clients_per_address", c.max_clients_per_address, {.min = 1, .max = 256});
  c.access.write_clients = client_list(s, "write_clients");
  c.access.read_clients = client_list(s, "read_clients");
  c.idle_timeout_s = s.get_or<double>("idle_timeout_s", c.idle_timeout_s, {.min = 0.1, .max = 86400});
  c.frame_timeout_s = s.get_or<double>("frame_timeout_s", c.frame_timeout_s, {.min = 0.01, .max = 60});
  return c;
}

RtuServerConfig load_rtu_server_config(const config::YamlReader& s) {
  s.reject_unknown_keys({"enabled", "device", "baud", "parity", "data_bits", "stop_bits", "unit_id"});
  RtuServerConfig c;
  c.enabled = s.get_or<bool>("enabled", c.enabled);
  c.device = s.get_or<std::string>("device", c.device);
  c.baud = s.get_or<int>("baud", c.baud, {.min = 1200, .max = 921600});
  if (s.has("parity")) c.parity = s.get_enum("parity", {"N", "E", "O"})[0];
  c.data_bits = s.get_or<int>("data_bits", c.data_bits, {.min = 7, .max = 8});
  c.stop_bits = s.get_or<int>("stop_bits", c.stop_bits, {.min = 1, .max = 2});
  c.unit_id = s.get_or<int>("unit_id", c.unit_id, {.min = 1, .max = 247});
  return c;
}

}  // namespace tdh::drivers::modbus
