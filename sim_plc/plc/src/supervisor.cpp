#include "tdh/sim/plc/supervisor.hpp"

namespace tdh::sim::plc {

const char* to_string(VisionCommand c) {
  switch (c) {
    case VisionCommand::none: return "none";
    case VisionCommand::calib_start: return "CALIB_START";
    case VisionCommand::calib_done: return "CALIB_DONE";
    case VisionCommand::calib_accept: return "CALIB_ACCEPT";
    case VisionCommand::calib_reject: return "CALIB_REJECT";
    case VisionCommand::calib_abort: return "CALIB_ABORT";
    case VisionCommand::confirm_cameras: return "CONFIRM_CAMERAS";
    case VisionCommand::calib_reference: return "CALIB_REFERENCE";
  }
  return "?";
}

const char* to_string(CommandState s) {
  switch (s) {
    case CommandState::idle: return "idle";
    case CommandState::executing: return "executing";
    case CommandState::completed: return "completed";
    case CommandState::failed: return "failed";
    case CommandState::refused: return "refused";
    case CommandState::unknown: return "unknown";
  }
  return "?";
}

const char* to_string(StaleReason r) {
  switch (r) {
    case StaleReason::none: return "none";
    case StaleReason::link_down: return "link_down";
    case StaleReason::heartbeat_lost: return "heartbeat_lost";
    case StaleReason::results_invalid: return "results_invalid";
    case StaleReason::setpoint_invalid: return "setpoint_invalid";
    case StaleReason::counter_stalled: return "counter_stalled";
    case StaleReason::not_fresh: return "not_fresh";
  }
  return "?";
}

LinkSupervisor::LinkSupervisor(LinkSupervisionSpec spec) : spec_(spec) {}

void LinkSupervisor::latch_stop() {
  if (latched_) return;
  latched_ = true;
  counter_at_stop_ = last_counter_;
}

Gate LinkSupervisor::update(double t_s, const VisionInput& in) {
  Gate g;
  if (!in.link_ok) {
    if (link_down_since_s_ < 0.0) link_down_since_s_ = t_s;
    g.reason = StaleReason::link_down;
    g.stop_latched = latched_;
    // A dead link also means no heartbeat; the counter history is kept so a
    // reconnect with the old counter does not count as fresh.
    return g;
  }
  link_down_since_s_ = -1.0;

  if (!have_hb_ || in.vision_heartbeat != last_hb_) {
    have_hb_ = true;
    last_hb_ = in.vision_heartbeat;
    last_hb_change_s_ = t_s;
  }
  g.heartbeat_ok = t_s - last_hb_change_s_ <= spec_.heartbeat_timeout_s;

  if (!have_counter_ || in.result_counter != last_counter_) {
    g.fresh = true;
    have_counter_ = true;
    last_counter_ = in.result_counter;
    unchanged_scans_ = 0;
  } else {
    ++unchanged_scans_;
  }

  if (!g.heartbeat_ok) {
    g.reason = StaleReason::heartbeat_lost;
  } else if (!in.results_valid) {
    g.reason = StaleReason::results_invalid;
  } else if (!in.setpoint_valid) {
    g.reason = StaleReason::setpoint_invalid;
  } else if (unchanged_scans_ >= spec_.stale_scans) {
    g.reason = StaleReason::counter_stalled;
  } else if (latched_ && last_counter_ == counter_at_stop_) {
    g.reason = StaleReason::not_fresh;
  } else {
    g.reason = StaleReason::none;
    g.usable = true;
    latched_ = false;
  }
  g.stop_latched = latched_;
  return g;
}

}  // namespace tdh::sim::plc
