#pragma once
// Supervision of the vision link, evaluated every scan: is the data fresh
// enough to move on? The set-points are usable only while the link answers,
// the vision heartbeat changes, results-valid is set, the set-points decode
// valid and the result counter keeps changing. When they stop being usable
// while the robot follows them, the motion controller makes a controlled stop
// (latched); it resumes only once the counter has changed after the stop.
#include "tdh/sim/plc/vision_io.hpp"
#include "tdh/sim/scenario_plc.hpp"

#include <cstdint>
#include <optional>

namespace tdh::sim::plc {

enum class StaleReason : std::uint8_t {
  none,
  link_down,         // the read failed (no answer, exception, decode error)
  heartbeat_lost,    // vision heartbeat unchanged for heartbeat_timeout_s
  results_invalid,   // results-valid cleared by the box
  setpoint_invalid,  // malformed or out-of-range set-point
  counter_stalled,   // result counter unchanged for stale_scans scans
  not_fresh,         // after a stop: waiting for a new result
};
const char* to_string(StaleReason r);

struct Gate {
  bool usable = false;          // the set-point may be followed this scan
  bool fresh = false;           // the result counter changed this scan
  bool heartbeat_ok = false;
  StaleReason reason = StaleReason::link_down;
  bool stop_latched = false;    // a controlled stop is in force until fresh data
};

class LinkSupervisor {
 public:
  explicit LinkSupervisor(LinkSupervisionSpec spec);
  // Evaluate one scan at t_s.
  Gate update(double t_s, const VisionInput& in);
  // Latches a controlled stop (the program was following set-points when the
  // gate closed); cleared by the first usable scan with a counter different
  // from the one at the stop.
  void latch_stop();
  bool stop_latched() const { return latched_; }
  double last_heartbeat_change_s() const { return last_hb_change_s_; }
  double link_down_since_s() const { return link_down_since_s_; }

 private:
  LinkSupervisionSpec spec_;
  bool have_hb_ = false;
  std::uint32_t last_hb_ = 0;
  double last_hb_change_s_ = 0.0;
  bool have_counter_ = false;
  std::uint32_t last_counter_ = 0;
  int unchanged_scans_ = 0;
  bool latched_ = false;
  std::uint32_t counter_at_stop_ = 0;
  double link_down_since_s_ = -1.0;  // < 0: link up
};

}  // namespace tdh::sim::plc
