#include "tdh/service/transports.hpp"

#include "tdh/drivers/can/can_bridge.hpp"
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/can_map.hpp"

#include <thread>

namespace tdh::service {

namespace {

class ModbusTcpTransport : public Transport {
 public:
  ModbusTcpTransport(plc::RegisterImage& image, drivers::modbus::TcpServerConfig cfg) : server_(image, cfg) {}
  void start() override { server_.start(); }
  void stop() override { server_.stop(); }
  std::string describe() const override { return "modbus tcp on port " + std::to_string(server_.port()); }
  std::uint16_t tcp_port() const override { return server_.port(); }

 private:
  drivers::modbus::TcpServer server_;
};

class ModbusRtuTransport : public Transport {
 public:
  ModbusRtuTransport(plc::RegisterImage& image, drivers::modbus::RtuServerConfig cfg)
      : device_(cfg.device), server_(image, cfg) {}
  void start() override { server_.start(); }
  void stop() override { server_.stop(); }
  std::string describe() const override { return "modbus rtu on " + device_; }

 private:
  std::string device_;
  drivers::modbus::RtuServer server_;
};

// The CAN bridge owns its thread's loop; a lost interface is reopened by the link.
class CanTransport : public Transport {
 public:
  CanTransport(plc::RegisterImage& image, const drivers::can::CanBusConfig& cfg,
               std::shared_ptr<const plc::CanMap> map)
      : iface_(cfg.iface),
        link_(drivers::can::bridge_socket_options(*map, cfg.iface), cfg.retry_period()),
        bridge_(std::move(map), image, link_) {}
  ~CanTransport() override { stop(); }
  void start() override {
    thread_ = std::jthread([this](std::stop_token st) { bridge_.run(st); });
  }
  void stop() override {
    if (!thread_.joinable()) return;
    thread_.request_stop();
    thread_.join();
  }
  std::string describe() const override { return "can bridge on " + iface_; }

 private:
  std::string iface_;
  drivers::can::CanLink link_;
  drivers::can::CanBridge bridge_;
  std::jthread thread_;
};

}  // namespace

std::vector<std::unique_ptr<Transport>> make_transports(const FieldbusConfig& cfg, plc::RegisterImage& image,
                                                        std::shared_ptr<const plc::RegisterMap> map,
                                                        const std::string& register_map_path) {
  std::vector<std::unique_ptr<Transport>> out;
  if (cfg.tcp.enabled) out.push_back(std::make_unique<ModbusTcpTransport>(image, cfg.tcp));
  if (cfg.rtu.enabled) out.push_back(std::make_unique<ModbusRtuTransport>(image, cfg.rtu));
  if (cfg.can.enabled)
    out.push_back(std::make_unique<CanTransport>(image, cfg.can, plc::load_can_map(register_map_path, map)));
  return out;
}

}  // namespace tdh::service
