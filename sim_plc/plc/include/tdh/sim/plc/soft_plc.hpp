#pragma once
// One deterministic PLC scan, independent of the fieldbus and of wall time:
//   1. the plant moves over (t_prev, t] with the motion command of the last scan;
//   2. the encoders sample the joints; the supervisor judges the vision input;
//   3. the program steps; its motion request is gated (follow_vision obeys the
//      set-point only while the supervisor says usable, else a controlled stop);
//   4. the outputs (heartbeat, encoder feedback, command) are returned for the
//      fieldbus master to write.
// The same inputs at the same times give the same outputs: unit tests script
// VisionInput and call scan() directly; tdh-simplc calls it from the scan loop.
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/plc/encoders.hpp"
#include "tdh/sim/plc/plant.hpp"
#include "tdh/sim/plc/programs.hpp"
#include "tdh/sim/plc/supervisor.hpp"
#include "tdh/sim/scenario_plc.hpp"

#include <limits>
#include <memory>
#include <deque>
#include <string>
#include <vector>

namespace tdh::sim::plc {

struct ScanRecord {
  double t_s = 0.0;
  ScanContext ctx;            // what the program saw
  ProgramOutput out;          // what it asked for
  bool moving_on_vision = false;  // the set-point was obeyed this scan
  Joints commanded;           // target handed to the motion controller
  MotionMode motion_mode = MotionMode::stopped;
  std::vector<std::string> events;  // "safety_stop:link_down", "grab_ok:3:0.004", ...
};

struct PlcCounters {
  int safety_stops = 0;
  int grabs_attempted = 0;
  int grabs_succeeded = 0;
  int pipes_racked = 0;
};

class SoftPlc {
 public:
  SoftPlc(const World& world, PipesScenario pipes, const PlcSpec& spec, std::unique_ptr<Program> program,
          const Joints& start, unsigned seed, double t0_s);

  // One scan at t_s (> previous t_s).
  // latch_s: the scan's nominal start on its cycle grid (a PLC's cyclic task
  // latches its inputs there and its clock says so), at or before t_s; the
  // encoders are read as of it and encoder_time reports it. NaN: t_s.
  PlcOutputs scan(double t_s, const VisionInput& in, double latch_s = std::numeric_limits<double>::quiet_NaN());

  const ScanRecord& last() const { return last_; }
  const Plant& plant() const { return plant_; }
  Plant& plant() { return plant_; }
  Program& program() { return *program_; }
  const Program& program() const { return *program_; }
  const PlcCounters& counters() const { return n_; }
  const LinkSupervisor& supervisor() const { return sup_; }
  WorldState world_state() const { return plant_.state(t_prev_); }
  // The program needs the vision box (trip-out, calibration), so a dead link fails it.
  bool needs_vision() const;

 private:
  const World& world_;
  PlcSpec spec_;
  Plant plant_;
  Encoders enc_;
  LinkSupervisor sup_;
  std::unique_ptr<Program> program_;
  double t_prev_;
  std::uint16_t heartbeat_ = 0;
  // The motion command applied over the next interval.
  enum class Apply : std::uint8_t { stop, track } apply_ = Apply::stop;
  Joints apply_target_;
  // Velocity feed-forward while following vision: the set-points of the
  // last few new results (time of arrival, joints), differenced over them.
  struct SetpointSample {
    double t_s;
    Joints q;
  };
  std::deque<SetpointSample> recent_sp_;
  std::uint32_t last_result_ = 0;
  Joints apply_velocity_{0.0, 0.0, 0.0};
  double apply_speed_ = 1.0;
  bool followed_last_scan_ = false;
  double next_pipe_at_s_ = -1.0;
  ScanRecord last_;
  PlcCounters n_;
};

}  // namespace tdh::sim::plc
