#pragma once
// The CAN fieldbus settings of the box (a `can` section of the service's
// YAML), so an integrator picks Modbus, CAN or both by configuration:
//
//   can:
//     enabled: true
//     iface: can0          # SocketCAN interface (bit rate is set with ip link)
//     reopen_retry_s: 0.2  # how often a lost interface is retried
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/drivers/can/can_bridge.hpp"

#include <chrono>
#include <string>

namespace tdh::config {
class YamlReader;
}

namespace tdh::drivers::can {

struct CanBusConfig {
  bool enabled = false;
  std::string iface = "can0";
  double reopen_retry_s = 0.2;
  std::chrono::milliseconds retry_period() const {
    return std::chrono::milliseconds{static_cast<long>(reopen_retry_s * 1000.0 + 0.5)};
  }
};

// Reads the section (all keys optional, unknown keys rejected); throws
// config::ConfigError naming the file and key.
CanBusConfig load_can_bus_config(const config::YamlReader& section);

}  // namespace tdh::drivers::can
