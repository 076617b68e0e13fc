// config/vision.yaml: every section loader the service runs at start (the
// service's own sections, the PLC handshake, Modbus TCP and RTU with the
// access lists, the camera source, CAN). Any input either loads or is a
// ConfigError naming the file and the key; nothing else may escape.
#include "fuzz_common.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/camera/source_config.hpp"
#include "tdh/drivers/can/can_config.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/handshake.hpp"
#include "tdh/service/service_config.hpp"

#include <string>

using namespace tdh;

namespace {

template <typename F>
void section(const config::YamlReader& root, const char* key, F&& load) {
  try {
    if (auto s = root.optional_child(key)) load(*s);
  } catch (const config::ConfigError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::optional<config::YamlReader> root;
  try {
    root = config::YamlReader::load_string(text, "vision.yaml");
  } catch (const config::ConfigError&) {
    return 0;
  }
  try {
    (void)service::parse_service_config(*root);
  } catch (const config::ConfigError&) {
  }
  section(*root, "plc_contract", [](const config::YamlReader& s) {
    if (auto h = s.optional_child("handshake")) (void)plc::load_handshake_config(*h);
  });
  section(*root, "modbus_tcp", [](const config::YamlReader& s) { (void)drivers::modbus::load_tcp_server_config(s); });
  section(*root, "modbus_rtu", [](const config::YamlReader& s) { (void)drivers::modbus::load_rtu_server_config(s); });
  section(*root, "camera", [](const config::YamlReader& s) { (void)drivers::camera::parse_camera_config(s); });
  section(*root, "can", [](const config::YamlReader& s) { (void)drivers::can::load_can_bus_config(s); });
  return 0;
}
