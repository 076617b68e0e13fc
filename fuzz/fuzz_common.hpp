#pragma once
// Shared by the fuzz targets: the product's register map and a scratch file
// for the loaders that take a path. Each target defines
// LLVMFuzzerTestOneInput; libFuzzer drives it in the clang build
// (scripts/fuzz.sh), replay_main.cpp replays the committed corpus with it in
// the normal build (ctest: fuzz_replay_*).
#include "tdh/plc/register_map.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <unistd.h>

namespace tdh::fuzz {

inline std::string source_file(const char* relative) { return std::string(TDH_SOURCE_DIR) + "/" + relative; }

inline std::shared_ptr<const plc::RegisterMap> product_map() {
  static auto map = plc::load_register_map(source_file("config/register_map.yaml"));
  return map;
}

// A file of this process for loaders that read a path (the scenario and
// samples loaders). Under TMPDIR (the fuzz script points it at /dev/shm).
inline std::string scratch_path(const char* suffix) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir ? dir : "/tmp") + "/tdh-fuzz-" + std::to_string(::getpid()) + suffix;
}

inline std::string write_scratch(const std::uint8_t* data, std::size_t size, const char* suffix) {
  const std::string p = scratch_path(suffix);
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data),
                                                              static_cast<std::streamsize>(size));
  return p;
}

// A property the target checks was violated: abort, so that libFuzzer (and
// the replay) report the input.
[[noreturn]] inline void violated(const char* what) {
  std::fprintf(stderr, "fuzz property violated: %s\n", what);
  std::abort();
}

}  // namespace tdh::fuzz
