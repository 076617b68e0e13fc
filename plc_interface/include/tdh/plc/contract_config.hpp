#pragma once
// The `plc_contract` section of config/vision.yaml: which register map the box
// serves and the handshake timings. Fieldbus transports have their own
// sections (modbus_tcp, modbus_rtu, can) read by their drivers.
//
//   plc_contract:
//     register_map: register_map.yaml    # relative to vision.yaml's directory
//     handshake: {results_max_age_s: 0.5, plc_heartbeat_timeout_s: 1.0}
#include "tdh/plc/handshake.hpp"

#include <string>

namespace tdh::config {
class YamlReader;
}

namespace tdh::plc {

struct ContractConfig {
  std::string register_map_path;  // resolved against the config file's directory
  HandshakeConfig handshake;
};

// vision_root: the whole vision.yaml. A missing section gives the defaults
// (register_map.yaml beside vision.yaml).
ContractConfig load_contract_config(const config::YamlReader& vision_root);

}  // namespace tdh::plc
