#pragma once
// The PLC programs, as explicit state machines: trip-out (grab the hanging
// stand the vision box finds and rack it), in-situ calibration (sweep the LED
// tool through the calibration sector while the box calibrates), idle and
// manual jog. Every state change is one log line (spdlog):
//   "tripout: wait_pipe -> track (valid pipe, counter 1234)".
//
// A program sees only what a real PLC sees: the decoded vision registers, the
// supervisor's verdict on them, the encoders and the gripper's "jaws closed /
// pipe in jaws" sensor. It never sees the truth of the world.
#include "tdh/sim/plc/encoders.hpp"
#include "tdh/sim/plc/motion.hpp"
#include "tdh/sim/plc/plant.hpp"
#include "tdh/sim/plc/supervisor.hpp"
#include "tdh/sim/plc/vision_io.hpp"
#include "tdh/sim/scenario_plc.hpp"

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tdh::sim::plc {

struct ScanContext {
  double t_s = 0.0;
  double dt_s = 0.0;
  VisionInput vision;
  Gate gate;
  EncoderReading encoders;
  GripperState gripper = GripperState::open;
  std::optional<GrabOutcome> grab;  // the jaws finished closing this scan
  bool motion_at_rest = true;
};

enum class MotionKind : std::uint8_t {
  hold,           // controlled stop, then stay
  move_to,        // to `target` at speed_fraction (PLC-generated moves: rack, return, sweep)
  follow_vision,  // the vision set-point for the joints in `follow`, `target` for the others; gated
};

struct ProgramOutput {
  MotionKind motion = MotionKind::hold;
  Joints target;
  std::array<bool, 3> follow{true, true, true};
  double speed_fraction = 1.0;
  std::optional<bool> close_gripper;  // true: close, false: open
  std::optional<bool> led_tool;       // mount / unmount the LED calibration tool
  std::optional<bool> leds;
  std::optional<double> lift_fraction;  // the held stand is lifted this fraction of its clearance (0..1)
  VisionCommand command = VisionCommand::none;  // written every scan with command_seq
  std::uint16_t command_seq = 0;
  bool pipe_racked = false;           // a stand was released in the rack this scan
  bool grab_attempt = false;          // the gripper was told to close on a pipe this scan
  std::uint16_t reference_pose = 0;   // holding reference_pose: the taught pose held at, 0 moving
};

enum class ProgramStatus : std::uint8_t { running, finished, failed };

class Program {
 public:
  virtual ~Program() = default;
  virtual const char* name() const = 0;
  virtual const char* state_name() const = 0;
  virtual ProgramOutput step(const ScanContext& ctx) = 0;
  ProgramStatus status() const { return status_; }
  const std::string& failure() const { return failure_; }

 protected:
  void finish() { status_ = ProgramStatus::finished; }
  void fail(std::string why);
  // One log line per transition.
  void log_transition(const char* from, const char* to, const std::string& why) const;

 private:
  ProgramStatus status_ = ProgramStatus::running;
  std::string failure_;
};

// ---- (a) trip-out ----
enum class TripoutState : std::uint8_t { wait_pipe, track, approach, close, lift, rack, release, ret, done, failed };
const char* to_string(TripoutState s);

struct TripoutCounters {
  int grabs_attempted = 0;
  int grabs_succeeded = 0;
  int pipes_racked = 0;
};

class TripoutProgram : public Program {
 public:
  // max_pipes: stop after racking this many (0: run until stopped).
  TripoutProgram(const RobotSpec& robot, TripoutSpec spec, int max_pipes);
  const char* name() const override { return "tripout"; }
  const char* state_name() const override { return to_string(state_); }
  TripoutState state() const { return state_; }
  ProgramOutput step(const ScanContext& ctx) override;
  const TripoutCounters& counters() const { return n_; }

 private:
  void go(TripoutState s, double t_s, const std::string& why);
  ProgramOutput follow(const ScanContext& ctx, bool all_joints) const;
  RobotSpec robot_;
  TripoutSpec spec_;
  int max_pipes_;
  TripoutState state_ = TripoutState::wait_pipe;
  double entered_s_ = 0.0;
  int settled_scans_ = 0;
  // Where the settled streak's speed window began: time and the reported
  // gripper's offset from the set-point (x, y in the gripper plane).
  double settle_t0_s_ = 0.0;
  double settle_err0_[2] = {0.0, 0.0};
  int attempts_this_pipe_ = 0;
  std::size_t next_slot_ = 0;
  Joints rack_target_;
  TripoutCounters n_;
};

// ---- (b) in-situ calibration ----
enum class CalibState : std::uint8_t {
  start,        // write CALIB_START, wait for the acknowledgement
  mount,        // LED tool on, LEDs lit, move to the first raster point
  sweep,        // the raster through the sector
  signal_done,  // write CALIB_DONE, wait for the acknowledgement
  wait_result,  // the box solves and runs its accuracy test
  decide,       // write CALIB_ACCEPT or CALIB_REJECT, wait for the acknowledgement
  unmount,      // tool off, back to the ready pose
  accepted,
  rejected,
  failed,
};
const char* to_string(CalibState s);

// The raster of the sweep: rows of constant d2, theta3 swept end to end,
// alternating direction (serpentine), thesis 3.6.2.
std::vector<Joints> calibration_raster(const CalibrationSweep& sweep, int rows);

class CalibrationProgram : public Program {
 public:
  CalibrationProgram(const RobotSpec& robot, const CalibrationSweep& sweep, CalibrationProgramSpec spec,
                     Joints ready, std::uint16_t first_seq = 1);
  const char* name() const override { return "calibrate"; }
  const char* state_name() const override { return to_string(state_); }
  CalibState state() const { return state_; }
  ProgramOutput step(const ScanContext& ctx) override;
  bool accepted() const { return state_ == CalibState::accepted; }
  const std::vector<Joints>& raster() const { return raster_; }

 private:
  void go(CalibState s, double t_s, const std::string& why);
  void send(VisionCommand c);
  // The box's answer to our last command: unknown while it has not
  // acknowledged this sequence (or the link is down), else its state.
  CommandState answer(const VisionInput& in) const;
  RobotSpec robot_;
  CalibrationSweep sweep_;
  CalibrationProgramSpec spec_;
  Joints ready_;
  std::vector<Joints> raster_;
  std::size_t waypoint_ = 0;
  CalibState state_ = CalibState::start;
  double entered_s_ = -1.0;  // < 0 until the first scan
  bool started_ = false;
  VisionCommand cmd_ = VisionCommand::none;
  std::uint16_t seq_;
  bool accept_ = false;
  CalibState final_ = CalibState::accepted;
};

// ---- (b') the surveyed reference poses (CALIB_REFERENCE, thesis 6.2.2) ----
enum class ReferenceState : std::uint8_t {
  start,     // write CALIB_REFERENCE, wait for executing
  mount,     // LED tool on, LEDs lit
  move,      // to the next taught pose (reference_pose 0)
  hold,      // at rest there, reference_pose = its number, until the box has recorded it
  wait_result,  // every pose recorded: the box fits the arm error and re-solves
  decide,    // CALIB_ACCEPT or CALIB_REJECT by the calibration's thresholds
  unmount,
  accepted,
  rejected,
  failed,
};
const char* to_string(ReferenceState s);

// After a calibration (the box keeps its sweep): the LED tool is held at each
// taught pose (the survey poses, in the survey file's order), the box
// records each, fits the arm-error polynomial to the survey and re-solves;
// the new proposal is accepted like a calibration's.
class ReferenceProgram : public Program {
 public:
  ReferenceProgram(std::vector<Joints> poses, CalibrationProgramSpec spec, Joints ready, std::uint16_t first_seq = 1);
  const char* name() const override { return "reference"; }
  const char* state_name() const override { return to_string(state_); }
  ReferenceState state() const { return state_; }
  ProgramOutput step(const ScanContext& ctx) override;

 private:
  void go(ReferenceState s, double t_s, const std::string& why);
  void send(VisionCommand c);
  CommandState answer(const VisionInput& in) const;
  std::vector<Joints> poses_;
  CalibrationProgramSpec spec_;
  Joints ready_;
  std::size_t pose_ = 0;
  ReferenceState state_ = ReferenceState::start;
  double entered_s_ = -1.0;
  bool started_ = false;
  VisionCommand cmd_ = VisionCommand::none;
  std::uint16_t seq_;
  bool accept_ = false;
  ReferenceState final_ = ReferenceState::accepted;
};

// ---- (c) idle and manual jog ----
class IdleProgram : public Program {
 public:
  // Without a jog target: hold where the robot is. With one: move there at
  // speed_fraction of the max velocities, then hold.
  IdleProgram(std::optional<Joints> jog_target, double speed_fraction);
  const char* name() const override { return jog_ ? "jog" : "idle"; }
  const char* state_name() const override { return moving_ ? "jogging" : "holding"; }
  ProgramOutput step(const ScanContext& ctx) override;
  // Operator jog while running (e.g. from a pendant); the next scans move there.
  void jog_to(const Joints& target);

 private:
  std::optional<Joints> jog_;
  double speed_fraction_;
  bool moving_ = false;
};

}  // namespace tdh::sim::plc
