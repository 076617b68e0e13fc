// The stereo model file (model.yaml, written at CALIB_ACCEPT and read at
// every start) and the distortion file. Any input either parses or is a
// ConfigError; a model that parses is written back by format_model and must
// parse again (what the box saves, it can load after a restart).
#include "fuzz_common.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/config/model_file.hpp"

using namespace tdh;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const vision::StereoModel m = config::parse_model(text, "model.yaml");
    const std::string again = config::format_model(m);
    try {
      (void)config::parse_model(again, "model.yaml (written back)");
    } catch (const config::ConfigError& e) {
      std::fprintf(stderr, "%s\n", e.what());
      fuzz::violated("a model that parsed does not parse again after format_model");
    }
  } catch (const config::ConfigError&) {
  }
  try {
    (void)config::parse_distortion(text, "distortion.yaml");
  } catch (const config::ConfigError&) {
  }
  return 0;
}
