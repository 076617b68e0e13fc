#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/modbus/server.hpp"

namespace tdh::drivers::modbus {

TcpServerConfig load_tcp_server_config(const config::YamlReader& s) {
  s.reject_unknown_keys({"enabled", "bind", "port", "max_clients", "idle_timeout_s", "frame_timeout_s"});
  TcpServerConfig c;
  c.enabled = s.get_or<bool>("enabled", c.enabled);
  c.bind = s.get_or<std::string>("bind", c.bind);
  c.port = static_cast<std::uint16_t>(s.get_or<int>("port", c.port, {.min = 1, .max = 65535}));
  c.max_clients = s.get_or<int>("max_clients", c.max_clients, {.min = 1, .max = 256});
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
