#pragma once
// The pipes of the simulated trip-out (DESIGN.md section 5): the stand being
// pulled hangs near-vertically from the elevator, crosses the gripper plane in
// the workspace (y0 1.5-2.0 m, x0 +-0.45 m), sways like a pendulum and rises
// at the lift speed until the elevator stops; pipes already racked in the
// fingerboard stand around it as clutter. Read from the `pipes` and `clutter`
// sections of a scenario file.
#include "tdh/sim/world_state.hpp"

#include <array>
#include <random>
#include <string>
#include <vector>

namespace tdh::sim {

struct PipeSpec {
  bool present = true;               // false: the no-pipe scenario
  double diameter_m = 0.073;         // 2 7/8 in tubing
  double albedo = 0.12;              // dark steel
  double length_m = 9.0;             // one stand, modelled as one segment
  double below_plane_m = 3.0;        // how far the stand reaches below the gripper plane when presented
  double pivot_height_m = 6.0;       // elevator hang point above the gripper plane
  // Each new pipe's rest crossing point is drawn uniformly from these ranges
  // (after the explicit `positions`, if any, are used up).
  std::array<double, 2> x_m{-0.30, 0.30};
  std::array<double, 2> y_m{1.60, 1.90};
  std::vector<Vec2> positions;       // explicit crossing points (x0, y0) for the first pipes
  double max_tilt_rad = 0.0175;      // rest tilt of the axis from vertical, drawn in [0, max]
  double sway_amplitude_m = 0.02;    // pendulum sway at the gripper plane
  double sway_frequency_hz = 0.25;
  double lift_speed_m_s = 0.25;      // the elevator pulls the stand up at this speed...
  double lift_travel_m = 1.0;        // ...for this far after the pipe is presented, then stops
  double racked_clear_m = 0.5;       // the stand is lifted this far while held, before racking
};

// Racked pipes in the fingers (clutter); some as dark as the target, some wider.
struct ClutterSpec {
  std::vector<ClutterPipe> racked;
};

struct PipesScenario {
  PipeSpec pipe;
  ClutterSpec clutter;
};

// Reads the `pipes` and `clutter` sections; absent sections keep the defaults
// (a default clutter set is used when `clutter` is absent). ConfigError names
// file and key.
PipesScenario load_pipes(const std::string& scenario_file);
PipesScenario default_pipes();

// The moving pipes. Deterministic for a seed: the same scenario and seed give
// the same pipe positions, tilts and sway phases.
class PipeField {
 public:
  PipeField(PipesScenario scenario, unsigned seed);

  // Hangs the next pipe in the well centre area at t_s (new position, tilt,
  // sway phase). Does nothing in the no-pipe scenario.
  void present_next(double t_s);
  // The pipe leaves the world without being racked (e.g. the run ends).
  void clear_current();

  // Gripper closed at the true gripper point g0 at t_s: the pipe is caught
  // when its true crossing is within tolerance_m of g0 (horizontal distance).
  // Returns the miss distance (m); on a catch the pipe is held from now on.
  double try_grab(double t_s, const Vec3& g0, double tolerance_m, bool* caught);
  // While held, the pipe follows the gripper point; lift raises it along its axis.
  void update_held(const Vec3& g0, double lift_m);
  // Opening the gripper: a held pipe becomes racked clutter where it stands.
  void release_to_rack();

  bool has_current() const { return current_.visible; }
  bool holding() const { return current_.held; }
  std::uint32_t current_id() const { return current_.id; }

  // The true pipe at t_s (rest pose + sway + lift), and the racked clutter.
  PipeState state_at(double t_s) const;
  const std::vector<ClutterPipe>& racked() const { return racked_; }
  const PipeSpec& spec() const { return scenario_.pipe; }

 private:
  PipesScenario scenario_;
  std::mt19937 rng_;
  std::size_t next_position_ = 0;
  std::uint32_t next_id_ = 1;
  PipeState current_;       // visible == false when there is none
  double presented_t_s_ = 0.0;
  Vec2 rest_xy_{0.0, 1.75};
  Vec2 tilt_xy_{0.0, 0.0};  // pivot offset per metre of height
  Vec2 sway_dir_{1.0, 0.0};
  double sway_phase_rad_ = 0.0;
  Vec3 held_g0_{0, 0, 0};
  double held_lift_m_ = 0.0;
  double held_below_m_ = 0.0;
  std::vector<ClutterPipe> racked_;
};

}  // namespace tdh::sim
