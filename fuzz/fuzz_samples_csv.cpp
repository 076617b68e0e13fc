// The calibration samples CSV (x0,y0,z0,theta1,xl,yl,xr,yr[,d2]) that
// tdh-calib solve reads and the box writes during a calibration. Any input
// either reads or is a ConfigError naming the file and the line; every row
// read is finite.
#include "fuzz_common.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/config/samples_csv.hpp"

#include <cmath>

using namespace tdh;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string file = fuzz::write_scratch(data, size, ".csv");
  try {
    config::for_each_sample(file, [](const config::SampleRow& r) {
      if (!r.p0.allFinite() || !std::isfinite(r.theta1_rad) || !r.left_px.allFinite() || !r.right_px.allFinite()) {
        fuzz::violated("a sample row with a non-finite value was returned");
      }
    });
  } catch (const config::ConfigError&) {
  }
  return 0;
}
