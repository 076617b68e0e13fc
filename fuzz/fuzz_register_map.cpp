// The register-map YAML (config/register_map.yaml, the PLC contract): the
// loader with all its validation, the CAN section on top of it, and the
// generated documents of a map that loads. Any input either loads or is a
// ConfigError naming the file; nothing else may escape.
#include "fuzz_common.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/plc/can_map.hpp"
#include "tdh/plc/docgen.hpp"

#include <string>

using namespace tdh;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::shared_ptr<const plc::RegisterMap> map;
  try {
    map = plc::parse_register_map(text, "fuzz.yaml");
  } catch (const config::ConfigError&) {
    return 0;
  }
  (void)plc::render_register_map_markdown(*map);
  (void)plc::render_register_tags_csv(*map);
  try {
    (void)plc::parse_can_map(text, "fuzz.yaml", map);
  } catch (const config::ConfigError&) {
  }
  return 0;
}
