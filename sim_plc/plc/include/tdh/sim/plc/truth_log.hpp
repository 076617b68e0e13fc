#pragma once
// The truth log: one row per scan with the truth and what the PLC saw, for
// end-to-end tests and the accuracy report. CSV (header line, comma
// separated) or JSON lines, chosen by the file extension (.csv / .jsonl).
// Columns (SI units, times CLOCK_MONOTONIC seconds):
//   t_s, program, state, link_ok, gate_usable, gate_reason, motion,
//   true_theta1_rad, true_d2_m, true_theta3_rad,         joints as they really are
//   enc_theta1_rad, enc_d2_m, enc_theta3_rad, enc_counter, enc_sample_t_s,   as reported
//   sp_valid, sp_theta1_rad, sp_d2_m, sp_theta3_rad,     set-points received
//   result_counter, vision_heartbeat, followed,
//   true_gripper_x_m, true_gripper_y_m, true_gripper_z_m,
//   pipe_id, pipe_grab_x_m, pipe_grab_y_m, pipe_grab_z_m,  true pipe crossing of the gripper plane
//   joint_speed, events                                   |v| of the joint velocity vector; ';'-joined events
#include "tdh/sim/plc/soft_plc.hpp"

#include <cstdio>
#include <string>
#include <vector>

namespace tdh::sim::plc {

class TruthLog {
 public:
  // Throws std::runtime_error when the file cannot be created or the
  // extension is neither .csv nor .jsonl.
  explicit TruthLog(const std::string& path);
  ~TruthLog();
  TruthLog(const TruthLog&) = delete;
  TruthLog& operator=(const TruthLog&) = delete;

  // `injected`: the faults the soft PLC injected in this scan ("fault:camera_stop",
  // "fault:knock:right:0,1,0", ...), logged with its events, so a test times
  // its checks from the scan the fault came in.
  void write(const SoftPlc& plc, const WorldState& truth, const std::vector<std::string>& injected = {});
  void flush();

 private:
  std::FILE* f_ = nullptr;
  bool json_ = false;
};

}  // namespace tdh::sim::plc
