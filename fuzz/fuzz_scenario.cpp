// The scenario loader (config/scenarios/*.yaml): the world (rig, robot, LED
// tool, sweep), the pipes and the soft PLC's spec, each from the same file as
// tdh-simplc and tdh-calib read it. Any input either loads or is a
// ConfigError naming the file and the key; nothing else may escape.
#include "fuzz_common.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/scenario_plc.hpp"
#include "tdh/sim/world.hpp"

using namespace tdh;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string file = fuzz::write_scratch(data, size, ".yaml");
  try {
    const sim::World world = sim::load_world(file);
    (void)sim::load_plc_spec(file, world);
  } catch (const config::ConfigError&) {
  }
  try {
    (void)sim::load_pipes(file);
  } catch (const config::ConfigError&) {
  }
  return 0;
}
