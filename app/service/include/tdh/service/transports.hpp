#pragma once
// The fieldbuses the box serves its register image on, as one small
// interface with the lifecycle every driver here has (start, stop): Modbus
// TCP, Modbus RTU and CAN, built from the `modbus_tcp`, `modbus_rtu` and
// `can` sections of vision.yaml (ServiceConfig::fieldbus). Each transport
// runs on its own thread and only reads and writes the image; the loop never
// waits for one. `tdh-vision run` and `link-test` build theirs here, so both
// serve exactly what the configuration enables.
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/service/service_config.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tdh::service {

class Transport {
 public:
  virtual ~Transport() = default;
  // Binds / opens and starts the thread; throws std::runtime_error naming
  // the port or device. A CAN interface that is down is not an error: it is
  // retried (can.reopen_retry_s).
  virtual void start() = 0;
  virtual void stop() = 0;  // joins; idempotent
  virtual std::string describe() const = 0;  // for the log: "modbus tcp on port 1502"
  // The bound TCP port (config port 0: ephemeral); 0 for the other kinds.
  virtual std::uint16_t tcp_port() const { return 0; }
};

// Every enabled transport of the configuration, not yet started.
// `register_map_path` is the map file (the CAN map lives in it).
std::vector<std::unique_ptr<Transport>> make_transports(const FieldbusConfig& cfg, plc::RegisterImage& image,
                                                        std::shared_ptr<const plc::RegisterMap> map,
                                                        const std::string& register_map_path);

}  // namespace tdh::service
