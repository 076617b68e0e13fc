#include "tdh/drivers/can/can_config.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <net/if.h>

namespace tdh::drivers::can {

CanBusConfig load_can_bus_config(const config::YamlReader& section) {
  section.reject_unknown_keys({"enabled", "iface", "reopen_retry_s"});
  CanBusConfig c;
  c.enabled = section.get_or<bool>("enabled", c.enabled);
  c.iface = section.get_or<std::string>("iface", c.iface);
  if (c.iface.empty() || c.iface.size() >= IFNAMSIZ) {
    section.fail("iface", "expected a network interface name of 1.." + std::to_string(IFNAMSIZ - 1) + " characters");
  }
  c.reopen_retry_s = section.get_or<double>("reopen_retry_s", c.reopen_retry_s, {0.01, 60.0});
  return c;
}

}  // namespace tdh::drivers::can
