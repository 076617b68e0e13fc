#include "tdh/plc/contract_config.hpp"

#include "tdh/config/yaml_reader.hpp"

#include <filesystem>

namespace tdh::plc {

ContractConfig load_contract_config(const config::YamlReader& root) {
  ContractConfig c;
  std::string map = "register_map.yaml";
  if (auto s = root.optional_child("plc_contract")) {
    s->reject_unknown_keys({"register_map", "handshake"});
    map = s->get_or<std::string>("register_map", map);
    if (auto h = s->optional_child("handshake")) c.handshake = load_handshake_config(*h);
  }
  std::filesystem::path p(map);
  if (p.is_relative()) p = std::filesystem::path(root.file()).parent_path() / p;
  c.register_map_path = p.lexically_normal().string();
  return c;
}

}  // namespace tdh::plc
