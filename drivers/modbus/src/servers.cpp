#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/modbus/server.hpp"

namespace tdh::drivers::modbus {

ModbusServers::ModbusServers(plc::RegisterImage& image, TcpServerConfig tcp, RtuServerConfig rtu)
    : tcp_cfg_(std::move(tcp)), rtu_cfg_(std::move(rtu)) {
  if (tcp_cfg_.enabled) tcp_ = std::make_unique<TcpServer>(image, tcp_cfg_);
  if (rtu_cfg_.enabled) rtu_ = std::make_unique<RtuServer>(image, rtu_cfg_);
}

ModbusServers ModbusServers::from_config(plc::RegisterImage& image, const config::YamlReader& root) {
  TcpServerConfig tcp;
  RtuServerConfig rtu;
  if (auto s = root.optional_child("modbus_tcp")) tcp = load_tcp_server_config(*s);
  if (auto s = root.optional_child("modbus_rtu")) rtu = load_rtu_server_config(*s);
  return ModbusServers(image, tcp, rtu);
}

void ModbusServers::start() {
  if (tcp_) tcp_->start();
  if (rtu_) rtu_->start();
}

void ModbusServers::stop() {
  if (tcp_) tcp_->stop();
  if (rtu_) rtu_->stop();
}

}  // namespace tdh::drivers::modbus
