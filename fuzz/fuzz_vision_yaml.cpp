// config/vision.yaml as the service reads it at start: parse_service_config,
// which runs every section's loader (plc_contract with the handshake,
// modbus_tcp and modbus_rtu with the access lists, can, camera, detect,
// model, robot, filter, health, calibration, logging, web). The loaders run
// in order and the first refusal ends the file, so each top-level section
// of the input is then parsed again on its own: a mutation of web: is
// reached even when an earlier section is refused. Any input either loads
// or is a ConfigError naming the file and the key; nothing else may escape.
#include "fuzz_common.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/service/service_config.hpp"

#include <string>

using namespace tdh;

namespace {

void parse(const config::YamlReader& root) {
  try {
    (void)service::parse_service_config(root);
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
  parse(*root);
  for (const auto& kv : root->node()) {
    // A key that is not a name was refused above (reject_unknown_keys).
    if (!kv.first.IsScalar()) continue;
    YAML::Node one;
    one[kv.first.Scalar()] = kv.second;
    parse(config::YamlReader(one, "vision.yaml"));
  }
  return 0;
}
