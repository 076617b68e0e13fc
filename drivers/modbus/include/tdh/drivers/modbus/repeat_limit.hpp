#pragma once
// At most one log line per interval for a recurring fieldbus condition (line
// noise on an RS-485 pair gives a bad frame every few hundred ms for hours):
// the first occurrence is logged at once, later ones within the interval are
// counted, and the next line says how many were suppressed. Time comes in as
// an argument (the box's monotonic clock).
#include <cstdint>

namespace tdh::drivers::modbus {

class RepeatLimit {
 public:
  explicit RepeatLimit(double interval_s) : interval_s_(interval_s) {}
  // True when this occurrence is to be logged; `suppressed` is then the
  // number of occurrences not logged since the last line.
  bool allow(double now_s, std::uint64_t& suppressed) {
    if (logged_ && now_s - last_s_ < interval_s_) {
      ++suppressed_;
      return false;
    }
    suppressed = suppressed_;
    suppressed_ = 0;
    logged_ = true;
    last_s_ = now_s;
    return true;
  }

 private:
  double interval_s_;
  double last_s_ = 0.0;
  bool logged_ = false;
  std::uint64_t suppressed_ = 0;
};

}  // namespace tdh::drivers::modbus
