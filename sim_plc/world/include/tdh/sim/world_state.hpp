#pragma once
// The moving truth of the simulated world at one instant: where the robot
// really is, where each pipe really hangs, what is racked in the fingers, and
// whether the calibration LEDs are lit. The soft PLC (sim_plc/plc) produces one
// WorldState per scan; the stereo renderer (sim_plc/render) asks a
// WorldTimeline for the state at a camera capture instant and draws it with
// the static truth of World (rig, robot spec, LED tool).
//
// One clock: every t_s is CLOCK_MONOTONIC seconds (monotonic_now_s()), the
// same clock the truth log, the encoder sample times and the camera capture
// timestamps use.
//
// Frames: everything is in the base frame {0} (x0 right, y0 forward, z0 up).
// The cameras are rigid in {1} and turn with true_joints.theta1_rad
// (vision::torso_to_base / base_to_torso).
#include "tdh/sim/world.hpp"

#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <vector>

namespace tdh::sim {

// CLOCK_MONOTONIC in seconds.
double monotonic_now_s();

// A pipe segment: a straight cylinder from `bottom_m` along the unit
// direction `axis_dir` (pointing up) for `length_m`.
struct PipeSegment {
  Vec3 bottom_m{0.0, 1.75, -3.0};
  Vec3 axis_dir{0.0, 0.0, 1.0};
  double diameter_m = 0.073;
  double length_m = 8.0;
  // Diffuse grey level 0 (black) .. 1 (white) for the renderer; the target
  // pipe is dark (DESIGN.md section 5), clutter may be as dark or lighter.
  double albedo = 0.12;

  Vec3 top_m() const { return bottom_m + length_m * axis_dir; }
};

// Where the axis of a segment crosses the horizontal plane z0 = plane_z_m;
// nullopt when the axis is (nearly) parallel to the plane or the crossing is
// outside the segment.
std::optional<Vec3> plane_crossing(const PipeSegment& pipe, double plane_z_m);

// The pipe being tripped out (hanging from the elevator) or one held by the gripper.
struct PipeState {
  PipeSegment segment;
  // True crossing of the axis with the gripper plane: the point a grab must
  // reach (the truth the vision box's grab point is judged against).
  Vec3 grab_point_m{0.0, 1.75, 0.0};
  std::uint32_t id = 0;      // 1, 2, ... in order of appearance
  bool is_target = true;     // the pipe the vision box should find
  bool visible = true;       // false between racking one pipe and presenting the next
  bool held = false;         // in the closed gripper (moves with the tool, no sway)
};

// A pipe standing racked in the fingerboard: clutter for the detector.
struct ClutterPipe {
  PipeSegment segment;
};

struct WorldState {
  double t_s = 0.0;               // CLOCK_MONOTONIC seconds
  Joints true_joints;             // where the joints really are (the encoders report these, quantised and late)
  Vec3 true_gripper_p0{0, 0, 0};  // true gripper point in {0}, including the arm sag (thesis 6.1.5)
  double gripper_plane_z_m = 0.0; // z0 of the gripper plane (h0); the kinematics put it at z0 = 0
  bool gripper_closed = false;
  bool led_tool_mounted = false;
  bool leds_on = false;
  std::vector<Vec3> true_led_points_m;  // filled when the LED tool is mounted (true_led_points())
  std::vector<PipeState> pipes;   // the hanging/held pipe(s)
  std::vector<ClutterPipe> racked;
};

// Linear interpolation of two states at t_s (a.t_s <= t_s <= b.t_s): joints,
// gripper point, LED points and pipe poses are interpolated, discrete fields
// (flags, pipe list, racked list) come from the earlier state `a`. Pipes are
// matched by id; a pipe present only in `a` is taken as is.
WorldState interpolate(const WorldState& a, const WorldState& b, double t_s);

// A bounded, thread-safe history of world states, one per PLC scan. The
// simulator pushes; the renderer (another thread) asks for the state at a
// capture instant.
class WorldTimeline {
 public:
  // capacity: samples kept (at 10 ms scans, 512 is about 5 s of history).
  // hold_s: how far past the newest sample a request is still answered,
  // extrapolated at the velocity of the last scan (covers the time to the
  // next scan; the discrete fields are the newest state's).
  explicit WorldTimeline(std::size_t capacity = 512, double hold_s = 0.05);

  void push(WorldState s);  // t_s must not decrease; an older sample is dropped
  // The state at t_s, interpolated between the two samples around it. nullopt
  // when t_s is older than the history or later than newest + hold_s (or empty).
  std::optional<WorldState> at(double t_s) const;
  std::optional<WorldState> latest() const;
  std::size_t size() const;

 private:
  mutable std::mutex mu_;
  std::deque<WorldState> hist_;
  std::size_t capacity_;
  double hold_s_;
};

}  // namespace tdh::sim
