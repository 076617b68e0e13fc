#pragma once
// The plant the soft PLC controls: the robot joints driven by the motion
// controller, the gripper, the LED calibration tool, and the pipes. Its
// state() is the truth (WorldState) the renderer draws and the truth log
// records. The plant alone decides whether a grab catches the pipe, from the
// TRUE gripper point (with arm sag) and the TRUE pipe crossing.
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/plc/motion.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/sim/world_state.hpp"

#include <optional>

namespace tdh::sim::plc {

enum class GripperState : std::uint8_t { open, closing, closed, opening };
const char* to_string(GripperState g);

// The outcome of one gripper close, reported once when the jaws are shut.
struct GrabOutcome {
  bool caught = false;
  double miss_m = 0.0;       // horizontal distance true gripper - true pipe crossing at the close
  std::uint32_t pipe_id = 0;
};

struct PlantConfig {
  double gripper_close_s = 0.25;
  double gripper_open_s = 0.25;
  double grab_tolerance_m = 0.02;
};

class Plant {
 public:
  Plant(const World& world, PipesScenario pipes, PlantConfig cfg, const Joints& start, unsigned seed);

  MotionController& motion() { return motion_; }
  const MotionController& motion() const { return motion_; }

  // Advance the gripper, the held pipe and the lift to t_s (call once per scan
  // after moving the joints).
  void step(double t_s, double dt_s);

  void close_gripper(double t_s);
  void open_gripper(double t_s);  // a held pipe is released into the rack
  GripperState gripper() const { return gripper_; }
  // Set by step() on the scan the jaws finish closing; taken once.
  std::optional<GrabOutcome> take_grab_outcome();

  void set_lift(double lift_m) { lift_m_ = lift_m; }
  void mount_led_tool(bool mounted) { led_mounted_ = mounted; }
  void set_leds(bool on) { leds_on_ = on; }

  void present_next_pipe(double t_s) { pipes_.present_next(t_s); }
  bool pipe_present() const { return pipes_.has_current(); }
  bool holding_pipe() const { return pipes_.holding(); }
  const PipeField& pipes() const { return pipes_; }

  Joints true_joints() const { return motion_.position(); }
  Vec3 true_gripper() const;
  // A point of the LED tool's bar `height_m` above the gripper, as it really is.
  Vec3 true_tool_point(double height_m) const;
  WorldState state(double t_s) const;
  const World& world() const { return world_; }

 private:
  const World& world_;
  PipeField pipes_;
  PlantConfig cfg_;
  MotionController motion_;
  GripperState gripper_ = GripperState::open;
  double gripper_done_s_ = 0.0;
  std::optional<GrabOutcome> outcome_;
  double lift_m_ = 0.0;
  bool led_mounted_ = false;
  bool leds_on_ = false;
  double d2_direction_ = 1.0;  // sign of the radial joint's last motion
};

}  // namespace tdh::sim::plc
