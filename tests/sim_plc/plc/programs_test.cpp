// The PLC programs and the scan on scripted vision input: no sockets, the
// test plays the vision box (set-points from the inverse kinematics of the
// true pipe, or deliberately wrong, stale or malformed).
#include "tdh/sim/plc/soft_plc.hpp"

#include <gtest/gtest.h>

#include <map>

#include <cmath>
#include <functional>

namespace tdh::sim::plc {
namespace {

constexpr double kDt = 0.010;

PipesScenario still_pipe(double x, double y) {
  PipesScenario p = default_pipes();
  p.pipe.sway_amplitude_m = 0.0;
  p.pipe.lift_speed_m_s = 0.0;
  p.pipe.max_tilt_rad = 0.0;
  p.pipe.positions = {{x, y}, {x + 0.1, y}};
  return p;
}

// A scripted vision box: a result every 3 scans (30 ms, thesis 2.5), the
// heartbeat every scan; the set-point from `aim` (the true pipe by default).
struct ScriptedVision {
  const World& world;
  int scan = 0;
  std::uint32_t counter = 100;
  std::uint32_t heartbeat = 7;
  bool freeze_counter = false;
  bool freeze_heartbeat = false;
  bool link = true;
  Vec2 offset{0.0, 0.0};

  VisionInput next(const SoftPlc& plc) {
    VisionInput in;
    in.link_ok = link;
    if (!freeze_heartbeat) ++heartbeat;
    if (!freeze_counter && scan % 3 == 0) ++counter;
    ++scan;
    in.online = true;
    in.vision_heartbeat = heartbeat;
    in.result_counter = counter;
    const WorldState w = plc.world_state();
    if (!w.pipes.empty() && !w.pipes.front().held) {
      const Vec2 target = w.pipes.front().grab_point_m.head<2>() + offset;
      const auto ik = vision::inverse(world.robot.geometry, target, world.robot.theta3_grab_rad);
      in.results_valid = true;
      in.target_in_reach = ik.ok();
      in.setpoint_valid = ik.ok();
      in.setpoint = ik.joints;
      in.grab_valid = true;
      in.grab_point_m = {target.x(), target.y(), 0.0};
    }
    return in;
  }
};

struct Harness {
  World world = default_world();
  PlcSpec spec = default_plc_spec(world);
  double t = 100.0;
  std::unique_ptr<SoftPlc> plc;
  ScriptedVision vision{world};

  void start(std::unique_ptr<Program> p, PipesScenario pipes) {
    plc = std::make_unique<SoftPlc>(world, std::move(pipes), spec, std::move(p), spec.tripout.ready, 3, t);
  }
  PlcOutputs step() {
    t += kDt;
    return plc->scan(t, vision.next(*plc));
  }
  // Scans until pred() or max_scans; returns whether pred() became true.
  bool run_until(const std::function<bool()>& pred, int max_scans) {
    for (int i = 0; i < max_scans; ++i) {
      step();
      if (pred()) return true;
    }
    return false;
  }
  TripoutProgram& tripout() { return dynamic_cast<TripoutProgram&>(plc->program()); }
  Joints q() const { return plc->plant().true_joints(); }
};

TEST(Tripout, GrabsTheTruePipeRacksItAndReturns) {
  Harness h;
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 1), still_pipe(0.15, 1.75));
  const std::size_t racked_before = h.plc->plant().pipes().racked().size();
  ASSERT_TRUE(h.run_until([&] { return h.plc->program().status() != ProgramStatus::running; }, 6000));
  EXPECT_EQ(h.plc->program().status(), ProgramStatus::finished);
  EXPECT_EQ(h.tripout().state(), TripoutState::done);
  EXPECT_EQ(h.plc->counters().grabs_attempted, 1);
  EXPECT_EQ(h.plc->counters().grabs_succeeded, 1);
  EXPECT_EQ(h.plc->counters().pipes_racked, 1);
  EXPECT_EQ(h.plc->counters().safety_stops, 0);
  // The stand now stands in the first rack slot.
  const auto& racked = h.plc->plant().pipes().racked();
  ASSERT_EQ(racked.size(), racked_before + 1);
  const Vec2 slot = h.spec.tripout.rack_slots_xy_m.front();
  EXPECT_NEAR(racked.back().segment.bottom_m.x(), slot.x(), 0.005);
  EXPECT_NEAR(racked.back().segment.bottom_m.y(), slot.y(), 0.005);
  // And the robot is back at the ready pose.
  EXPECT_NEAR(h.q().d2_m, h.spec.tripout.ready.d2_m, 1e-4);
}

TEST(Tripout, NextPipeAppearsAtANewPositionAfterRacking) {
  Harness h;
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 0), still_pipe(0.15, 1.75));
  ASSERT_TRUE(h.run_until([&] { return h.plc->counters().pipes_racked == 1; }, 6000));
  ASSERT_TRUE(h.run_until([&] { return h.plc->plant().pipe_present(); }, 500));
  const WorldState w = h.plc->world_state();
  EXPECT_EQ(w.pipes.front().id, 2u);
  EXPECT_NEAR(w.pipes.front().grab_point_m.x(), 0.25, 1e-9);
  ASSERT_TRUE(h.run_until([&] { return h.plc->counters().grabs_succeeded == 2; }, 6000));
}

// The grab is judged on the truth: a vision box that is 5 cm off makes the
// robot close on nothing, retry, and give up after max_attempts.
TEST(Tripout, AGrabSucceedsOnlyWhenTheTrueGripperIsAtTheTruePipe) {
  Harness h;
  h.vision.offset = {0.05, 0.0};
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 1), still_pipe(0.0, 1.7));
  ASSERT_TRUE(h.run_until([&] { return h.plc->program().status() != ProgramStatus::running; }, 8000));
  EXPECT_EQ(h.plc->program().status(), ProgramStatus::failed);
  EXPECT_EQ(h.plc->counters().grabs_attempted, h.spec.tripout.max_attempts);
  EXPECT_EQ(h.plc->counters().grabs_succeeded, 0);
}

// A pipe swaying fast (6 cm at 0.6 Hz, the fast-sway scenario): the arm,
// limited in acceleration, is within the tolerance of the set-point for a
// moment while it still runs the other way after the pipe reversed, and the
// pipe is gone by the time the jaws have shut. Closing only when the
// gripper also moves with the set-point catches the pipe at every attempt.
int grabs_missed(double max_relative_speed_m_s, int* racked) {
  Harness h;
  h.spec.tripout.approach_max_relative_speed_m_s = max_relative_speed_m_s;
  PipesScenario pipes = default_pipes();
  pipes.pipe.sway_amplitude_m = 0.06;
  pipes.pipe.sway_frequency_hz = 0.6;
  pipes.pipe.lift_speed_m_s = 0.0;
  pipes.pipe.max_tilt_rad = 0.0;
  h.spec.tripout.max_attempts = 100;
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 12), pipes);
  h.run_until([&] { return h.plc->program().status() != ProgramStatus::running; }, 60000);
  *racked = h.plc->counters().pipes_racked;
  return h.plc->counters().grabs_attempted - h.plc->counters().grabs_succeeded;
}

TEST(Tripout, OnAFastSwayingPipeTheJawsCloseOnlyWhenTheGripperMovesWithIt) {
  int racked = 0;
  const int missed = grabs_missed(0.06, &racked);
  EXPECT_EQ(racked, 12);
  EXPECT_LE(missed, 1);
  int racked_unchecked = 0;
  const int missed_unchecked = grabs_missed(0.0, &racked_unchecked);
  EXPECT_GT(missed_unchecked, missed) << "position alone closed on nothing no more often";
}

// A set-point the arm can never settle on (it jumps 3 cm every 0.1 s): the
// program fails after approach_timeout_s instead of approaching for ever.
TEST(Tripout, AnApproachThatNeverSettlesFailsAfterItsTimeout) {
  Harness h;
  h.spec.tripout.approach_timeout_s = 5.0;
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 1), still_pipe(0.0, 1.7));
  int scans = 0;
  ASSERT_TRUE(h.run_until(
      [&] {
        ++scans;
        h.vision.offset = {(scans / 10) % 2 ? 0.03 : -0.03, 0.0};
        return h.plc->program().status() != ProgramStatus::running;
      },
      3000));
  EXPECT_EQ(h.plc->program().status(), ProgramStatus::failed);
  EXPECT_EQ(h.plc->counters().grabs_attempted, 0);
  EXPECT_GT(scans, 500);  // the 5 s of approach, after the torso's turn
}

// Stale data mid-approach: the result counter stops changing. After
// stale_scans scans the robot makes a controlled stop, then does not move at
// all until a new result arrives, then resumes and completes the grab.
TEST(Tripout, StaleCounterMidApproachStopsUntilFreshData) {
  Harness h;
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 1), still_pipe(-0.2, 1.85));
  ASSERT_TRUE(h.run_until([&] { return h.tripout().state() == TripoutState::approach && h.q().d2_m > 0.55; }, 3000));
  ASSERT_GT(std::abs(h.plc->plant().motion().velocity().d2_m), 0.05);  // moving out
  h.vision.freeze_counter = true;
  int scans_to_stop_cmd = 0;
  while (h.plc->counters().safety_stops == 0 && scans_to_stop_cmd < 100) {
    h.step();
    ++scans_to_stop_cmd;
  }
  EXPECT_EQ(h.plc->counters().safety_stops, 1);
  EXPECT_LE(scans_to_stop_cmd, h.spec.link.stale_scans + 3);
  EXPECT_EQ(h.plc->last().events.front(), "safety_stop:counter_stalled");
  // Decelerating at max acceleration: each scan the speed drops by a_max dt until zero.
  double v_prev = std::abs(h.plc->plant().motion().velocity().d2_m);
  for (int i = 0; i < 200 && !h.plc->plant().motion().at_rest(); ++i) {
    h.step();
    const double v = std::abs(h.plc->plant().motion().velocity().d2_m);
    EXPECT_LE(v, v_prev + 1e-12);
    EXPECT_GE(v, v_prev - h.world.robot.max_acceleration[1] * kDt - 1e-12);
    v_prev = v;
  }
  ASSERT_TRUE(h.plc->plant().motion().at_rest());
  // No motion while the data stays stale, even though results_valid is set.
  const Joints stopped = h.q();
  for (int i = 0; i < 300; ++i) h.step();
  EXPECT_DOUBLE_EQ(h.q().theta1_rad, stopped.theta1_rad);
  EXPECT_DOUBLE_EQ(h.q().d2_m, stopped.d2_m);
  EXPECT_EQ(h.tripout().state(), TripoutState::approach);
  EXPECT_EQ(h.plc->counters().grabs_attempted, 0);
  // Fresh data: it moves again and finishes the job.
  h.vision.freeze_counter = false;
  ASSERT_TRUE(h.run_until([&] { return h.q().d2_m != stopped.d2_m; }, 10));
  ASSERT_TRUE(h.run_until([&] { return h.plc->program().status() != ProgramStatus::running; }, 6000));
  EXPECT_EQ(h.plc->counters().grabs_succeeded, 1);
}

// A lost vision heartbeat and a dead link stop the robot too.
TEST(Tripout, HeartbeatLossAndLinkLossAreSafetyStops) {
  for (int which = 0; which < 2; ++which) {
    Harness h;
    h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 1), still_pipe(0.3, 1.9));
    ASSERT_TRUE(h.run_until([&] { return h.tripout().state() == TripoutState::approach && h.q().d2_m > 0.55; }, 3000));
    if (which == 0) {
      h.vision.freeze_heartbeat = true;
    } else {
      h.vision.link = false;
    }
    int scans = 0;
    while (h.plc->counters().safety_stops == 0 && scans < 100) {
      h.step();
      ++scans;
    }
    EXPECT_EQ(h.plc->counters().safety_stops, 1);
    const int limit = which == 0 ? static_cast<int>(std::ceil(h.spec.link.heartbeat_timeout_s / kDt)) + 2 : 1;
    EXPECT_LE(scans, limit) << (which == 0 ? "heartbeat" : "link");
    // The deceleration starts on the next scan.
    const double v0 = std::abs(h.plc->plant().motion().velocity().d2_m);
    h.step();
    EXPECT_LT(std::abs(h.plc->plant().motion().velocity().d2_m), v0);
  }
}

// A malformed set-point (flagged invalid by the decoder) is not obeyed.
TEST(Tripout, InvalidSetpointIsNotObeyed) {
  Harness h;
  h.start(std::make_unique<TripoutProgram>(h.world.robot, h.spec.tripout, 1), still_pipe(0.0, 1.7));
  for (int i = 0; i < 300; ++i) {
    h.t += kDt;
    VisionInput in = h.vision.next(*h.plc);
    in.setpoint_valid = false;
    in.setpoint = {0.5, 1.2, -1.0};
    h.plc->scan(h.t, in);
  }
  EXPECT_EQ(h.tripout().state(), TripoutState::wait_pipe);
  EXPECT_NEAR(h.q().d2_m, h.spec.tripout.ready.d2_m, 1e-9);
  EXPECT_NEAR(h.q().theta1_rad, h.spec.tripout.ready.theta1_rad, 1e-9);
}

// ---- calibration, with a scripted box answering the command registers as
// the service does: START completes at once, DONE executes for 1 s (the
// solve) and ACCEPT for 0.2 s (the model's writes), then each ends with its
// scripted answer (completed unless the test says otherwise).
struct ScriptedCalibBox {
  std::uint16_t last_seq = 0;
  VisionCommand last_cmd = VisionCommand::none;
  CommandState state = CommandState::idle;
  bool calibrating = false, done = false, failed = false;
  double done_at_s = -1.0, answer_at_s = -1.0;
  double rms_m = 0.001, max_m = 0.004;
  VisionCommand decision = VisionCommand::none;
  std::map<VisionCommand, CommandState> answers;  // the final answer per command (default completed)
  double accept_execution_s = 0.2;                // ACCEPT executes this long before its answer

  CommandState answer(VisionCommand c) const {
    auto it = answers.find(c);
    return it == answers.end() ? CommandState::completed : it->second;
  }

  VisionInput next(double t, const PlcOutputs& out, std::uint32_t scan) {
    if (out.command_seq != last_seq && out.command != VisionCommand::none) {
      last_seq = out.command_seq;
      last_cmd = out.command;
      state = answer(last_cmd);
      if (last_cmd == VisionCommand::calib_start && state == CommandState::completed) calibrating = true;
      if (last_cmd == VisionCommand::calib_done && state == CommandState::completed) {
        state = CommandState::executing;
        done_at_s = t + 1.0;
      }
      if (last_cmd == VisionCommand::calib_accept || last_cmd == VisionCommand::calib_reject) {
        decision = last_cmd;
        if (last_cmd == VisionCommand::calib_accept && state != CommandState::refused) {
          state = CommandState::executing;
          answer_at_s = t + accept_execution_s;
        }
      }
    }
    if (done_at_s > 0.0 && t >= done_at_s) {
      done_at_s = -1.0;
      calibrating = false;
      done = true;
      state = CommandState::completed;
    }
    if (answer_at_s > 0.0 && t >= answer_at_s) {
      answer_at_s = -1.0;
      state = answer(VisionCommand::calib_accept);
    }
    VisionInput in;
    in.link_ok = true;
    in.online = true;
    in.plc_link_ok = scan > 20;  // the box needs a few heartbeats first
    in.vision_heartbeat = scan;
    in.result_counter = scan / 3;
    in.cmd_ack_seq = last_seq;
    in.cmd_ack_command = last_cmd;
    in.cmd_state = state;
    in.calibrating = calibrating;
    in.calibration_done = done;
    in.calibration_failed = failed;
    in.accuracy_valid = done;
    in.accuracy_points = 3000;
    in.accuracy_rms_m = rms_m;
    in.accuracy_max_m = max_m;
    return in;
  }
};

struct CalibRun {
  Harness h;
  ScriptedCalibBox box;
  double d2_min = 1e9, d2_max = -1e9, t3_min = 1e9, t3_max = -1e9, t1_dev = 0.0;
  bool leds_seen = false;

  void run() {
    h.spec.calibration.rows = 4;
    h.start(std::make_unique<CalibrationProgram>(h.world.robot, h.world.sweep, h.spec.calibration, h.spec.tripout.ready),
            default_pipes());
    PlcOutputs out;
    for (std::uint32_t i = 1; i < 20000 && h.plc->program().status() == ProgramStatus::running; ++i) {
      h.t += kDt;
      out = h.plc->scan(h.t, box.next(h.t, out, i));
      const WorldState w = h.plc->world_state();
      if (w.leds_on) {
        leds_seen = true;
        d2_min = std::min(d2_min, w.true_joints.d2_m);
        d2_max = std::max(d2_max, w.true_joints.d2_m);
        t3_min = std::min(t3_min, w.true_joints.theta3_rad);
        t3_max = std::max(t3_max, w.true_joints.theta3_rad);
        if (box.calibrating) t1_dev = std::max(t1_dev, std::abs(w.true_joints.theta1_rad - h.world.sweep.theta1_rad));
      }
    }
  }
  CalibrationProgram& prog() { return dynamic_cast<CalibrationProgram&>(h.plc->program()); }
};

TEST(Calibration, SweepsTheSectorAndAcceptsAGoodResult) {
  CalibRun r;
  r.run();
  EXPECT_EQ(r.h.plc->program().status(), ProgramStatus::finished);
  EXPECT_EQ(r.prog().state(), CalibState::accepted);
  EXPECT_EQ(r.box.decision, VisionCommand::calib_accept);
  ASSERT_TRUE(r.leds_seen);
  // The raster covers the 60 cm x 45 deg sector at theta1 = sweep.theta1.
  EXPECT_NEAR(r.d2_min, r.h.world.sweep.d2_m[0], 2e-3);
  EXPECT_NEAR(r.d2_max, r.h.world.sweep.d2_m[1], 2e-3);
  EXPECT_NEAR(r.t3_min, r.h.world.sweep.theta3_rad[0], 2e-3);
  EXPECT_NEAR(r.t3_max, r.h.world.sweep.theta3_rad[1], 2e-3);
  EXPECT_LT(r.t1_dev, 1e-3);
  EXPECT_FALSE(r.h.plc->world_state().led_tool_mounted);
}

// A PLC program must not take an acknowledgement for success: ACCEPT that
// the box answers failed (the model could not be written) fails the
// program, as do a refused START and a refused DONE, and an ACCEPT that
// stays executing past the result timeout.
TEST(Calibration, AFailedAcceptFailsTheProgram) {
  CalibRun r;
  r.box.answers[VisionCommand::calib_accept] = CommandState::failed;
  r.run();
  EXPECT_EQ(r.box.decision, VisionCommand::calib_accept);
  EXPECT_NE(r.prog().state(), CalibState::accepted);
  EXPECT_EQ(r.h.plc->program().status(), ProgramStatus::failed);
  EXPECT_EQ(r.h.plc->program().failure(), "CALIB_ACCEPT failed by the box (fault_code 0)");
}

TEST(Calibration, ARefusedCommandFailsTheProgram) {
  for (VisionCommand c : {VisionCommand::calib_start, VisionCommand::calib_done, VisionCommand::calib_accept}) {
    CalibRun r;
    r.box.answers[c] = CommandState::refused;
    r.run();
    EXPECT_EQ(r.box.last_cmd, c) << to_string(c);
    EXPECT_NE(r.prog().state(), CalibState::accepted) << to_string(c);
    EXPECT_EQ(r.h.plc->program().status(), ProgramStatus::failed) << to_string(c);
    EXPECT_EQ(r.h.plc->program().failure(), std::string(to_string(c)) + " refused by the box (fault_code 0)");
  }
}

TEST(Calibration, ExecutingIsNotDone) {
  CalibRun r;
  r.box.accept_execution_s = 1e9;  // the model's writes never finish
  r.run();
  EXPECT_EQ(r.box.decision, VisionCommand::calib_accept);
  EXPECT_NE(r.prog().state(), CalibState::accepted);
  EXPECT_EQ(r.h.plc->program().status(), ProgramStatus::failed);
  EXPECT_NE(r.h.plc->program().failure().find("CALIB_ACCEPT not completed within"), std::string::npos);
}

TEST(Calibration, RejectsAResultOutsideTheThresholds) {
  CalibRun r;
  r.box.rms_m = 0.0045;  // 4.5 mm rms > accept_max_rms_mm 3
  r.run();
  EXPECT_EQ(r.prog().state(), CalibState::rejected);
  EXPECT_EQ(r.box.decision, VisionCommand::calib_reject);
  EXPECT_EQ(r.h.plc->program().status(), ProgramStatus::failed);
}

TEST(Calibration, NoAcknowledgementFailsWithinTheTimeout) {
  Harness h;
  h.start(std::make_unique<CalibrationProgram>(h.world.robot, h.world.sweep, h.spec.calibration, h.spec.tripout.ready),
          default_pipes());
  int scans = 0;
  while (h.plc->program().status() == ProgramStatus::running && scans < 1000) {
    h.step();  // the scripted tripout vision never acknowledges commands
    ++scans;
  }
  EXPECT_EQ(dynamic_cast<CalibrationProgram&>(h.plc->program()).state(), CalibState::failed);
  EXPECT_NEAR(scans * kDt, h.spec.calibration.ack_timeout_s, 0.05);
}

TEST(Calibration, CommandWaitsForTheBoxToSeeTheHeartbeat) {
  CalibRun r;
  r.h.spec.calibration.rows = 2;
  r.h.start(std::make_unique<CalibrationProgram>(r.h.world.robot, r.h.world.sweep, r.h.spec.calibration,
                                                 r.h.spec.tripout.ready),
            default_pipes());
  PlcOutputs out;
  for (std::uint32_t i = 1; i <= 20; ++i) {
    r.h.t += kDt;
    out = r.h.plc->scan(r.h.t, r.box.next(r.h.t, out, i));
    EXPECT_EQ(out.command_seq, 0u) << "scan " << i;  // baseline while plc_link_ok is clear
  }
  r.h.t += kDt;
  out = r.h.plc->scan(r.h.t, r.box.next(r.h.t, out, 21));
  EXPECT_EQ(out.command, VisionCommand::calib_start);
  EXPECT_EQ(out.command_seq, 1u);
}

TEST(Calibration, RasterAlternatesDirectionRowByRow) {
  CalibrationSweep s;
  const auto r = calibration_raster(s, 3);
  ASSERT_EQ(r.size(), 6u);
  EXPECT_DOUBLE_EQ(r[0].theta3_rad, s.theta3_rad[0]);
  EXPECT_DOUBLE_EQ(r[1].theta3_rad, s.theta3_rad[1]);
  EXPECT_DOUBLE_EQ(r[2].theta3_rad, s.theta3_rad[1]);
  EXPECT_DOUBLE_EQ(r[3].theta3_rad, s.theta3_rad[0]);
  EXPECT_DOUBLE_EQ(r[4].d2_m, s.d2_m[1]);
}

TEST(Idle, HoldsAndJogMovesAtTheJogSpeed) {
  Harness h;
  h.start(std::make_unique<IdleProgram>(std::nullopt, 0.3), default_pipes());
  const Joints q0 = h.q();
  for (int i = 0; i < 100; ++i) h.step();
  EXPECT_DOUBLE_EQ(h.q().d2_m, q0.d2_m);

  Harness j;
  const Joints target{0.3, 0.9, -1.2};
  j.start(std::make_unique<IdleProgram>(target, 0.3), default_pipes());
  double vmax = 0.0;
  ASSERT_TRUE(j.run_until(
      [&] {
        vmax = std::max(vmax, std::abs(j.plc->plant().motion().velocity().theta1_rad));
        return std::string(j.plc->program().state_name()) == "holding";
      },
      2000));
  EXPECT_NEAR(j.q().theta1_rad, 0.3, 1e-6);
  EXPECT_NEAR(j.q().d2_m, 0.9, 1e-6);
  EXPECT_LE(vmax, 0.3 * j.world.robot.max_velocity[0] + 1e-12);
}

}  // namespace
}  // namespace tdh::sim::plc
