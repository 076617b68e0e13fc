#pragma once
// The soft PLC's part of a scenario file: the `plc` section (scan cycle,
// link supervision, encoders, programs) and the `camera_feed` section (frame
// rate of the simulated cameras). The world, calibration, validation, pipes
// and clutter sections are read by load_world() and load_pipes().
#include "tdh/sim/world.hpp"

#include <string>
#include <vector>

namespace tdh::sim {

struct EncoderSpec {
  double latency_s = 0.004;     // sample to register: the value the PLC writes is this old
  double noise_counts = 0.0;    // 1 sigma, in encoder counts (resolution steps)
  // Resolutions come from World::noise (encoder_theta_resolution_rad, encoder_d2_resolution_m).
};

struct LinkSupervisionSpec {
  int stale_scans = 10;              // result counter unchanged this many scans (3 frames at 30 Hz) -> controlled stop
  double heartbeat_timeout_s = 0.35; // vision heartbeat (10 Hz in the map) unchanged this long -> controlled stop
  double connect_timeout_s = 1.0;    // bounded: an unreachable vision box is an error, not a hang
  double response_timeout_s = 0.05;  // per request
  double link_lost_abort_s = 3.0;    // no answer this long while a program needs vision -> program fails
};

struct TripoutSpec {
  Joints ready;                      // waiting pose, gripper open, clear of the pipe
  double align_tolerance_rad = 0.05; // track -> approach once the torso faces the pipe within this
  double approach_tolerance_m = 0.008;  // reported gripper within this of the set-point...
  int settle_scans = 5;              // ...for this many consecutive scans -> close the gripper,
  // ...and moving with it: the reported gripper's speed against the
  // set-point, over the last 0.1 s (three camera frames) of the settled
  // scans, at most this (0: not checked). A swaying pipe reverses while the
  // arm, limited in acceleration, still runs the other way: within the
  // tolerance for a moment, gone by the time the jaws have shut.
  double approach_max_relative_speed_m_s = 0.06;
  // In approach this long without closing (a pipe swinging faster than the
  // arm can follow is only ever crossed): the program fails (0: never).
  double approach_timeout_s = 30.0;
  double grab_tolerance_m = 0.02;    // TRUE gripper within this of the TRUE pipe crossing -> caught
  double gripper_close_s = 0.25;
  double gripper_open_s = 0.25;
  double lift_s = 1.0;               // held stand is lifted clear before racking
  int max_attempts = 3;              // per pipe; then the program fails
  std::vector<Vec2> rack_slots_xy_m; // fingerboard positions (in the gripper plane), used in turn
  double present_delay_s = 0.5;      // after returning, the next pipe appears this much later
};

struct CalibrationProgramSpec {
  int rows = 7;                     // d2 steps of the raster
  double row_speed_fraction = 0.5;  // theta3 sweep speed as a fraction of its max velocity
  double mount_s = 0.5;             // mounting the LED tool and lighting the LEDs
  double ack_timeout_s = 2.0;       // command acknowledgement
  double result_timeout_s = 120.0;  // solve + accuracy test after CALIB_DONE
  double accept_max_rms_mm = 3.0;   // accept the new model only when the accuracy test is within these
  double accept_max_error_mm = 10.0;
};

struct PlcSpec {
  double scan_period_s = 0.010;
  LinkSupervisionSpec link;
  EncoderSpec encoders;
  TripoutSpec tripout;
  CalibrationProgramSpec calibration;
  double jog_speed_fraction = 0.3;  // manual jog moves at this fraction of max velocity
  double camera_frame_rate_hz = 30.0;  // camera_feed.frame_rate_hz (thesis 2.5: 30 ms frames)
};

// Reads `plc` and `camera_feed`; absent keys keep the defaults. Rack slots and
// the ready pose must be reachable by the robot of `world` (checked by IK).
PlcSpec load_plc_spec(const std::string& scenario_file, const World& world);
PlcSpec default_plc_spec(const World& world);

}  // namespace tdh::sim
