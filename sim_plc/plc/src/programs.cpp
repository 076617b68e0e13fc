#include "tdh/sim/plc/programs.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

namespace tdh::sim::plc {

void Program::fail(std::string why) {
  status_ = ProgramStatus::failed;
  failure_ = std::move(why);
  spdlog::error("{}: failed: {}", name(), failure_);
}

void Program::log_transition(const char* from, const char* to, const std::string& why) const {
  spdlog::info("{}: {} -> {} ({})", name(), from, to, why);
}

namespace {
bool near(const Joints& a, const Joints& b, double pos_eps) {
  return std::abs(a.theta1_rad - b.theta1_rad) <= pos_eps && std::abs(a.d2_m - b.d2_m) <= pos_eps &&
         std::abs(a.theta3_rad - b.theta3_rad) <= pos_eps;
}
// Encoders are quantised and late: "there" means within a few counts and at rest.
constexpr double kArrivedEps = 1e-3;
}  // namespace

// ---------------------------------------------------------------- trip-out

const char* to_string(TripoutState s) {
  switch (s) {
    case TripoutState::wait_pipe: return "wait_pipe";
    case TripoutState::track: return "track";
    case TripoutState::approach: return "approach";
    case TripoutState::close: return "close";
    case TripoutState::lift: return "lift";
    case TripoutState::rack: return "rack";
    case TripoutState::release: return "release";
    case TripoutState::ret: return "return";
    case TripoutState::done: return "done";
    case TripoutState::failed: return "failed";
  }
  return "?";
}

TripoutProgram::TripoutProgram(const RobotSpec& robot, TripoutSpec spec, int max_pipes)
    : robot_(robot), spec_(std::move(spec)), max_pipes_(max_pipes) {}

void TripoutProgram::go(TripoutState s, double t_s, const std::string& why) {
  log_transition(to_string(state_), to_string(s), why);
  state_ = s;
  entered_s_ = t_s;
  settled_scans_ = 0;
}

ProgramOutput TripoutProgram::follow(const ScanContext& ctx, bool all_joints) const {
  ProgramOutput o;
  o.motion = MotionKind::follow_vision;
  o.target = ctx.encoders.joints;
  // While tracking, the torso turns to face the pipe and the arm keeps its
  // ready extension; the approach then extends the radial joint.
  o.follow = {true, all_joints, true};
  if (!all_joints) o.target.d2_m = spec_.ready.d2_m;
  return o;
}

ProgramOutput TripoutProgram::step(const ScanContext& ctx) {
  ProgramOutput o;
  const double t = ctx.t_s;
  const bool pipe_seen = ctx.gate.usable && ctx.vision.target_in_reach;
  switch (state_) {
    case TripoutState::wait_pipe:
      o.motion = MotionKind::move_to;
      o.target = spec_.ready;
      if (pipe_seen && ctx.gripper == GripperState::open) {
        go(TripoutState::track, t, "valid pipe, result counter " + std::to_string(ctx.vision.result_counter));
        return follow(ctx, false);
      }
      return o;

    case TripoutState::track:
    case TripoutState::approach: {
      const bool approach = state_ == TripoutState::approach;
      o = follow(ctx, approach);
      if (ctx.gate.usable && !ctx.vision.target_in_reach) {
        go(TripoutState::wait_pipe, t, "target out of reach");
        o.motion = MotionKind::move_to;
        o.target = spec_.ready;
        return o;
      }
      if (!ctx.gate.usable) {
        // The supervisor stops the robot; do not count stale scans as settled,
        // and the approach's timeout counts from the end of the stop.
        settled_scans_ = 0;
        entered_s_ = t;
        return o;
      }
      const Joints& sp = ctx.vision.setpoint;
      if (!approach) {
        if (std::abs(sp.theta1_rad - ctx.encoders.joints.theta1_rad) <= spec_.align_tolerance_rad) {
          go(TripoutState::approach, t, "torso aligned");
        }
        return o;
      }
      if (spec_.approach_timeout_s > 0.0 && t - entered_s_ > spec_.approach_timeout_s) {
        const std::string why = "no close within " + std::to_string(spec_.approach_timeout_s).substr(0, 4) +
                                " s of approach: the gripper never settled on the set-point moving with it";
        go(TripoutState::failed, t, why);
        fail(why);
        o.motion = MotionKind::hold;
        return o;
      }
      const auto err = (vision::forward(robot_.geometry, ctx.encoders.joints) - vision::forward(robot_.geometry, sp))
                           .head<2>()
                           .eval();
      const double err_m = err.norm();
      settled_scans_ = err_m <= spec_.approach_tolerance_m ? settled_scans_ + 1 : 0;
      if (settled_scans_ == 1) {
        settle_t0_s_ = t;
        settle_err0_[0] = err.x();
        settle_err0_[1] = err.y();
      }
      bool moving_with_it = true;
      if (settled_scans_ >= spec_.settle_scans && spec_.approach_max_relative_speed_m_s > 0.0) {
        // The offset's change over at least 0.1 s: the set-point moves in
        // steps of one camera frame, so a shorter window sees its steps.
        constexpr double kSpeedWindowS = 0.1;
        const double dt = t - settle_t0_s_;
        if (dt < kSpeedWindowS) {
          moving_with_it = false;
        } else {
          const double speed = std::hypot(err.x() - settle_err0_[0], err.y() - settle_err0_[1]) / dt;
          moving_with_it = speed <= spec_.approach_max_relative_speed_m_s;
          // Start the window again from here.
          settle_t0_s_ = t;
          settle_err0_[0] = err.x();
          settle_err0_[1] = err.y();
        }
      }
      if (settled_scans_ >= spec_.settle_scans && moving_with_it) {
        ++n_.grabs_attempted;
        ++attempts_this_pipe_;
        go(TripoutState::close, t,
           "within " + std::to_string(err_m * 1000.0).substr(0, 5) + " mm for " + std::to_string(spec_.settle_scans) +
               " scans, attempt " + std::to_string(attempts_this_pipe_));
        o.close_gripper = true;
        o.grab_attempt = true;
      }
      return o;
    }

    case TripoutState::close:
      // Keep following the swaying pipe while the jaws shut.
      o = follow(ctx, true);
      if (ctx.grab) {
        if (ctx.grab->caught) {
          ++n_.grabs_succeeded;
          attempts_this_pipe_ = 0;
          go(TripoutState::lift, t, "pipe in jaws");
          o.motion = MotionKind::hold;
          o.lift_fraction = 0.0;
        } else {
          o.close_gripper = false;
          if (attempts_this_pipe_ >= spec_.max_attempts) {
            go(TripoutState::failed, t, "missed the pipe " + std::to_string(attempts_this_pipe_) + " times");
            fail("grab missed " + std::to_string(attempts_this_pipe_) + " times on one pipe");
            o.motion = MotionKind::hold;
          } else {
            go(TripoutState::track, t, "jaws closed on nothing, retry");
          }
        }
      }
      return o;

    case TripoutState::lift: {
      o.motion = MotionKind::hold;
      const double f = spec_.lift_s > 0.0 ? std::clamp((t - entered_s_) / spec_.lift_s, 0.0, 1.0) : 1.0;
      o.lift_fraction = f;
      if (f >= 1.0) {
        const Vec2 slot = spec_.rack_slots_xy_m[next_slot_ % spec_.rack_slots_xy_m.size()];
        const auto ik = vision::inverse(robot_.geometry, slot, robot_.theta3_grab_rad);
        rack_target_ = ik.ok() ? ik.joints : spec_.ready;
        go(TripoutState::rack, t, "lifted clear, to rack slot " + std::to_string(next_slot_));
        ++next_slot_;
      }
      return o;
    }

    case TripoutState::rack:
      o.motion = MotionKind::move_to;
      o.target = rack_target_;
      o.lift_fraction = 1.0;
      if (ctx.motion_at_rest && near(ctx.encoders.joints, rack_target_, kArrivedEps)) {
        go(TripoutState::release, t, "at the rack slot");
        o.motion = MotionKind::hold;
        o.close_gripper = false;
        o.pipe_racked = true;
        ++n_.pipes_racked;
      }
      return o;

    case TripoutState::release:
      o.motion = MotionKind::hold;
      if (ctx.gripper == GripperState::open) go(TripoutState::ret, t, "gripper open");
      return o;

    case TripoutState::ret:
      o.motion = MotionKind::move_to;
      o.target = spec_.ready;
      if (ctx.motion_at_rest && near(ctx.encoders.joints, spec_.ready, kArrivedEps)) {
        if (max_pipes_ > 0 && n_.pipes_racked >= max_pipes_) {
          go(TripoutState::done, t, std::to_string(n_.pipes_racked) + " pipes racked");
          finish();
        } else {
          go(TripoutState::wait_pipe, t, "at the ready pose");
        }
      }
      return o;

    case TripoutState::done:
    case TripoutState::failed:
      o.motion = MotionKind::hold;
      return o;
  }
  return o;
}

// ------------------------------------------------------------- calibration

const char* to_string(CalibState s) {
  switch (s) {
    case CalibState::start: return "start";
    case CalibState::mount: return "mount";
    case CalibState::sweep: return "sweep";
    case CalibState::signal_done: return "signal_done";
    case CalibState::wait_result: return "wait_result";
    case CalibState::decide: return "decide";
    case CalibState::unmount: return "unmount";
    case CalibState::accepted: return "accepted";
    case CalibState::rejected: return "rejected";
    case CalibState::failed: return "failed";
  }
  return "?";
}

std::vector<Joints> calibration_raster(const CalibrationSweep& sweep, int rows) {
  std::vector<Joints> out;
  rows = std::max(rows, 2);
  for (int i = 0; i < rows; ++i) {
    const double d2 = sweep.d2_m[0] + (sweep.d2_m[1] - sweep.d2_m[0]) * i / (rows - 1);
    const bool forward = i % 2 == 0;
    const double a = forward ? sweep.theta3_rad[0] : sweep.theta3_rad[1];
    const double b = forward ? sweep.theta3_rad[1] : sweep.theta3_rad[0];
    out.push_back({sweep.theta1_rad, d2, a});
    out.push_back({sweep.theta1_rad, d2, b});
  }
  return out;
}

CalibrationProgram::CalibrationProgram(const RobotSpec& robot, const CalibrationSweep& sweep,
                                       CalibrationProgramSpec spec, Joints ready, std::uint16_t first_seq)
    : robot_(robot),
      sweep_(sweep),
      spec_(spec),
      ready_(ready),
      raster_(calibration_raster(sweep, spec.rows)),
      seq_(static_cast<std::uint16_t>(first_seq - 1)) {}

void CalibrationProgram::go(CalibState s, double t_s, const std::string& why) {
  log_transition(to_string(state_), to_string(s), why);
  state_ = s;
  entered_s_ = t_s;
}

void CalibrationProgram::send(VisionCommand c) {
  cmd_ = c;
  ++seq_;
  if (seq_ == 0) seq_ = 1;  // 0 means "no command yet" to the box
  spdlog::info("{}: command {} seq {}", name(), to_string(c), seq_);
}

CommandState CalibrationProgram::answer(const VisionInput& in) const {
  if (!in.link_ok || in.cmd_ack_seq != seq_ || in.cmd_ack_command != cmd_) return CommandState::unknown;
  return in.cmd_state;
}

ProgramOutput CalibrationProgram::step(const ScanContext& ctx) {
  ProgramOutput o;
  const double t = ctx.t_s;
  if (entered_s_ < 0.0) entered_s_ = t;
  const double in_state_s = t - entered_s_;
  // A PLC program judges every answer: executing is not done; failed and
  // refused end the program (exit 3), as does no answer in time.
  const CommandState ans = answer(ctx.vision);
  const bool refused = ans == CommandState::refused || ans == CommandState::failed;
  const std::string why = fmt::format("{} {} by the box (fault_code {})", to_string(cmd_), to_string(ans),
                                      ctx.vision.fault_code);
  o.motion = MotionKind::hold;
  switch (state_) {
    case CalibState::start:
      if (!started_) {
        // The box takes a command only while it sees our heartbeat, and the
        // first sequence number it sees is a baseline, never a command: wait
        // for plc_link_ok with the command registers at "none".
        if (ctx.vision.link_ok && ctx.vision.plc_link_ok) {
          started_ = true;
          entered_s_ = t;
          send(VisionCommand::calib_start);
          spdlog::info("{}: operator start; requesting calibration mode", name());
        } else if (in_state_s > spec_.ack_timeout_s) {
          go(CalibState::failed, t, "the box does not see the PLC heartbeat");
          fail("the vision box never reported plc_link_ok");
        }
      } else if (ans == CommandState::completed) {
        go(CalibState::mount, t, "CALIB_START completed");
      } else if (refused) {
        go(CalibState::failed, t, why);
        fail(why);
      } else if (in_state_s > spec_.ack_timeout_s) {
        go(CalibState::failed, t, "no acknowledgement of CALIB_START");
        fail("no acknowledgement of CALIB_START within " + std::to_string(spec_.ack_timeout_s) + " s");
      }
      break;

    case CalibState::mount:
      o.motion = MotionKind::move_to;
      o.target = raster_.front();
      o.led_tool = true;
      if (in_state_s >= spec_.mount_s && ctx.motion_at_rest && near(ctx.encoders.joints, raster_.front(), kArrivedEps)) {
        waypoint_ = 1;
        o.leds = true;
        go(CalibState::sweep, t, "LED tool lit at the first raster point");
      }
      break;

    case CalibState::sweep:
      o.motion = MotionKind::move_to;
      o.target = raster_[waypoint_];
      o.speed_fraction = spec_.row_speed_fraction;
      if (ctx.motion_at_rest && near(ctx.encoders.joints, raster_[waypoint_], kArrivedEps)) {
        if (++waypoint_ >= raster_.size()) {
          send(VisionCommand::calib_done);
          go(CalibState::signal_done, t, "raster complete (" + std::to_string(raster_.size()) + " waypoints)");
          o.target = raster_.back();
        } else {
          o.target = raster_[waypoint_];
        }
      }
      break;

    case CalibState::signal_done:
      o.leds = false;
      // Executing: the box is solving; completed: already solved.
      if (ans == CommandState::executing || ans == CommandState::completed) {
        go(CalibState::wait_result, t, std::string("CALIB_DONE ") + to_string(ans));
      } else if (refused) {
        go(CalibState::failed, t, why);
        fail(why);
      } else if (in_state_s > spec_.ack_timeout_s) {
        go(CalibState::failed, t, "no acknowledgement of CALIB_DONE");
        fail("no acknowledgement of CALIB_DONE");
      }
      break;

    case CalibState::wait_result:
      if (refused) {
        final_ = CalibState::failed;
        go(CalibState::unmount, t, why);
        fail(why);
      } else if (ctx.vision.link_ok && ctx.vision.calibration_failed) {
        final_ = CalibState::failed;
        go(CalibState::unmount, t, "the box reports calibration failed");
        fail("the vision box reports the calibration failed");
      } else if (ctx.vision.link_ok && ctx.vision.calibration_done && ans == CommandState::completed) {
        const double rms_mm = ctx.vision.accuracy_rms_m * 1000.0;
        const double max_mm = ctx.vision.accuracy_max_m * 1000.0;
        accept_ = ctx.vision.accuracy_valid && rms_mm <= spec_.accept_max_rms_mm && max_mm <= spec_.accept_max_error_mm;
        send(accept_ ? VisionCommand::calib_accept : VisionCommand::calib_reject);
        go(CalibState::decide, t,
           fmt::format("accuracy rms {:.2f} mm max {:.2f} mm on {} points: {}", rms_mm, max_mm,
                       ctx.vision.accuracy_points, accept_ ? "accept" : "reject"));
      } else if (in_state_s > spec_.result_timeout_s) {
        final_ = CalibState::failed;
        go(CalibState::unmount, t, "no result");
        fail("no calibration result within " + std::to_string(spec_.result_timeout_s) + " s");
      }
      break;

    case CalibState::decide:
      // ACCEPT writes the model (executing meanwhile): only completed means
      // the model is installed. A failed or refused decision keeps the old
      // model and fails the program.
      if (ans == CommandState::completed) {
        final_ = accept_ ? CalibState::accepted : CalibState::rejected;
        go(CalibState::unmount, t, std::string(to_string(cmd_)) + " completed");
      } else if (refused) {
        final_ = CalibState::failed;
        go(CalibState::unmount, t, why);
        fail(why);
      } else if (ans != CommandState::executing && in_state_s > spec_.ack_timeout_s) {
        final_ = CalibState::failed;
        go(CalibState::unmount, t, "no acknowledgement of the decision");
        fail("no acknowledgement of " + std::string(to_string(cmd_)));
      } else if (in_state_s > spec_.result_timeout_s) {
        final_ = CalibState::failed;
        go(CalibState::unmount, t, std::string(to_string(cmd_)) + " still executing");
        fail(std::string(to_string(cmd_)) + " not completed within " + std::to_string(spec_.result_timeout_s) + " s");
      }
      break;

    case CalibState::unmount:
      o.motion = MotionKind::move_to;
      o.target = ready_;
      o.led_tool = false;
      o.leds = false;
      if (ctx.motion_at_rest && near(ctx.encoders.joints, ready_, kArrivedEps)) {
        go(final_, t, "tool off, at the ready pose");
        if (final_ == CalibState::accepted) {
          finish();
        } else if (final_ == CalibState::rejected) {
          fail("calibration rejected by the configured thresholds");
        }
      }
      break;

    case CalibState::accepted:
    case CalibState::rejected:
    case CalibState::failed:
      break;
  }
  o.command = cmd_;
  o.command_seq = seq_;
  return o;
}

// ------------------------------------------------------- reference poses

const char* to_string(ReferenceState s) {
  switch (s) {
    case ReferenceState::start: return "start";
    case ReferenceState::mount: return "mount";
    case ReferenceState::move: return "move";
    case ReferenceState::hold: return "hold";
    case ReferenceState::wait_result: return "wait_result";
    case ReferenceState::decide: return "decide";
    case ReferenceState::unmount: return "unmount";
    case ReferenceState::accepted: return "accepted";
    case ReferenceState::rejected: return "rejected";
    case ReferenceState::failed: return "failed";
  }
  return "?";
}

ReferenceProgram::ReferenceProgram(std::vector<Joints> poses, CalibrationProgramSpec spec, Joints ready,
                                   std::uint16_t first_seq)
    : poses_(std::move(poses)), spec_(spec), ready_(ready), seq_(static_cast<std::uint16_t>(first_seq - 1)) {}

void ReferenceProgram::go(ReferenceState s, double t_s, const std::string& why) {
  log_transition(to_string(state_), to_string(s), why);
  state_ = s;
  entered_s_ = t_s;
}

void ReferenceProgram::send(VisionCommand c) {
  cmd_ = c;
  ++seq_;
  if (seq_ == 0) seq_ = 1;
  spdlog::info("{}: command {} seq {}", name(), to_string(c), seq_);
}

CommandState ReferenceProgram::answer(const VisionInput& in) const {
  if (!in.link_ok || in.cmd_ack_seq != seq_ || in.cmd_ack_command != cmd_) return CommandState::unknown;
  return in.cmd_state;
}

ProgramOutput ReferenceProgram::step(const ScanContext& ctx) {
  ProgramOutput o;
  const double t = ctx.t_s;
  if (entered_s_ < 0.0) entered_s_ = t;
  const double in_state_s = t - entered_s_;
  const CommandState ans = answer(ctx.vision);
  const bool refused = ans == CommandState::refused || ans == CommandState::failed;
  const std::string why = fmt::format("{} {} by the box (fault_code {})", to_string(cmd_), to_string(ans),
                                      ctx.vision.fault_code);
  // A taught pose is held for this long at most before the box must have
  // recorded it (frames_per_pose frames at the camera rate, and margin).
  constexpr double kHoldTimeout_s = 10.0;
  o.motion = MotionKind::hold;
  switch (state_) {
    case ReferenceState::start:
      if (poses_.empty()) {
        go(ReferenceState::failed, t, "no taught poses");
        fail("the scenario has no reference poses (calibration.reference_poses)");
        break;
      }
      if (!started_) {
        if (ctx.vision.link_ok && ctx.vision.plc_link_ok) {
          started_ = true;
          entered_s_ = t;
          send(VisionCommand::calib_reference);
        } else if (in_state_s > spec_.ack_timeout_s) {
          go(ReferenceState::failed, t, "the box does not see the PLC heartbeat");
          fail("the vision box never reported plc_link_ok");
        }
      } else if (ans == CommandState::executing) {
        go(ReferenceState::mount, t, "CALIB_REFERENCE executing");
      } else if (refused || ans == CommandState::completed) {
        go(ReferenceState::failed, t, why);
        fail(why);
      } else if (in_state_s > spec_.ack_timeout_s) {
        go(ReferenceState::failed, t, "no acknowledgement of CALIB_REFERENCE");
        fail("no acknowledgement of CALIB_REFERENCE within " + std::to_string(spec_.ack_timeout_s) + " s");
      }
      break;

    case ReferenceState::mount:
      o.motion = MotionKind::move_to;
      o.target = poses_.front();
      o.led_tool = true;
      if (in_state_s >= spec_.mount_s) {
        o.leds = true;
        pose_ = 0;
        go(ReferenceState::move, t, "LED tool mounted and lit");
      }
      break;

    case ReferenceState::move:
      o.motion = MotionKind::move_to;
      o.target = poses_[pose_];
      if (refused) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, why);
        fail(why);
      } else if (ctx.motion_at_rest && near(ctx.encoders.joints, poses_[pose_], kArrivedEps)) {
        go(ReferenceState::hold, t, fmt::format("at rest at reference pose {} of {}", pose_ + 1, poses_.size()));
      }
      break;

    case ReferenceState::hold:
      o.motion = MotionKind::move_to;
      o.target = poses_[pose_];
      o.reference_pose = static_cast<std::uint16_t>(pose_ + 1);
      if (refused) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, why);
        fail(why);
      } else if (ctx.vision.link_ok && ctx.vision.reference_pose_recorded == static_cast<int>(pose_ + 1)) {
        o.reference_pose = 0;
        if (++pose_ >= poses_.size()) {
          o.leds = false;
          go(ReferenceState::wait_result, t, fmt::format("the box recorded all {} poses", poses_.size()));
        } else {
          go(ReferenceState::move, t, fmt::format("the box recorded pose {}", pose_));
        }
      } else if (in_state_s > kHoldTimeout_s) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, "pose not recorded");
        fail(fmt::format("the box did not record reference pose {} within {:.0f} s", pose_ + 1, kHoldTimeout_s));
      }
      break;

    case ReferenceState::wait_result:
      if (refused) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, why);
        fail(why);
      } else if (ans == CommandState::completed && ctx.vision.link_ok && ctx.vision.calibration_done) {
        const double rms_mm = ctx.vision.accuracy_rms_m * 1000.0;
        const double max_mm = ctx.vision.accuracy_max_m * 1000.0;
        accept_ = ctx.vision.accuracy_valid && rms_mm <= spec_.accept_max_rms_mm && max_mm <= spec_.accept_max_error_mm;
        send(accept_ ? VisionCommand::calib_accept : VisionCommand::calib_reject);
        go(ReferenceState::decide, t,
           fmt::format("re-solved with the survey: accuracy rms {:.2f} mm max {:.2f} mm on {} points: {}", rms_mm,
                       max_mm, ctx.vision.accuracy_points, accept_ ? "accept" : "reject"));
      } else if (in_state_s > spec_.result_timeout_s) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, "no result");
        fail("no reference result within " + std::to_string(spec_.result_timeout_s) + " s");
      }
      break;

    case ReferenceState::decide:
      if (ans == CommandState::completed) {
        final_ = accept_ ? ReferenceState::accepted : ReferenceState::rejected;
        go(ReferenceState::unmount, t, std::string(to_string(cmd_)) + " completed");
      } else if (refused) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, why);
        fail(why);
      } else if (in_state_s > spec_.result_timeout_s) {
        final_ = ReferenceState::failed;
        go(ReferenceState::unmount, t, std::string(to_string(cmd_)) + " not completed");
        fail(std::string(to_string(cmd_)) + " not completed within " + std::to_string(spec_.result_timeout_s) + " s");
      }
      break;

    case ReferenceState::unmount:
      o.motion = MotionKind::move_to;
      o.target = ready_;
      o.led_tool = false;
      o.leds = false;
      if (ctx.motion_at_rest && near(ctx.encoders.joints, ready_, kArrivedEps)) {
        go(final_, t, "tool off, at the ready pose");
        if (final_ == ReferenceState::accepted) {
          finish();
        } else if (final_ == ReferenceState::rejected) {
          fail("the re-solved model rejected by the configured thresholds");
        }
      }
      break;

    case ReferenceState::accepted:
    case ReferenceState::rejected:
    case ReferenceState::failed:
      break;
  }
  o.command = cmd_;
  o.command_seq = seq_;
  return o;
}

// ------------------------------------------------------------ idle and jog

IdleProgram::IdleProgram(std::optional<Joints> jog_target, double speed_fraction)
    : jog_(jog_target), speed_fraction_(speed_fraction), moving_(jog_target.has_value()) {}

void IdleProgram::jog_to(const Joints& target) {
  jog_ = target;
  if (!moving_) log_transition("holding", "jogging", "operator jog");
  moving_ = true;
}

ProgramOutput IdleProgram::step(const ScanContext& ctx) {
  ProgramOutput o;
  if (!moving_ || !jog_) {
    o.motion = MotionKind::hold;
    return o;
  }
  o.motion = MotionKind::move_to;
  o.target = *jog_;
  o.speed_fraction = speed_fraction_;
  if (ctx.motion_at_rest && near(ctx.encoders.joints, *jog_, kArrivedEps)) {
    log_transition("jogging", "holding", "at the jog target");
    moving_ = false;
  }
  return o;
}

}  // namespace tdh::sim::plc
