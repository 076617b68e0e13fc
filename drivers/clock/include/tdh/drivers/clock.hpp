#pragma once
// The one clock of the box and of the simulator: CLOCK_MONOTONIC. Every
// capture time, encoder stamp, register time and watchdog is on it, so times
// from the camera ring, the fieldbus threads and the loop compare directly
// (the simulator's processes share it on one machine). It never jumps with
// NTP or a manual date change, which a watchdog of 100 ms cannot tolerate.
#include <cstdint>
#include <time.h>

namespace tdh::drivers {

inline std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

inline double monotonic_s() { return static_cast<double>(monotonic_ns()) * 1e-9; }

}  // namespace tdh::drivers
