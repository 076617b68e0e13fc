#include "tdh/sim/plc/soft_plc.hpp"

#include <spdlog/spdlog.h>

#include <cmath>

namespace tdh::sim::plc {

namespace {
PlantConfig plant_config(const PlcSpec& s) {
  return {s.tripout.gripper_close_s, s.tripout.gripper_open_s, s.tripout.grab_tolerance_m};
}
}  // namespace

SoftPlc::SoftPlc(const World& world, PipesScenario pipes, const PlcSpec& spec, std::unique_ptr<Program> program,
                 const Joints& start, unsigned seed, double t0_s)
    : world_(world),
      spec_(spec),
      plant_(world, std::move(pipes), plant_config(spec), start, seed),
      enc_(encoder_config(world, spec.encoders, seed + 1)),
      sup_(spec.link),
      program_(std::move(program)),
      t_prev_(t0_s),
      apply_target_(plant_.true_joints()) {
  enc_.record(t0_s, plant_.true_joints());
  if (std::string(program_->name()) == "tripout") plant_.present_next_pipe(t0_s);
}

bool SoftPlc::needs_vision() const {
  const std::string n = program_->name();
  return n == "tripout" || n == "calibrate";
}

PlcOutputs SoftPlc::scan(double t_s, const VisionInput& in, double latch_s) {
  ScanRecord rec;
  rec.t_s = t_s;
  const double dt = std::max(t_s - t_prev_, 0.0);

  // 1. The plant over (t_prev, t].
  if (apply_ == Apply::track) {
    plant_.motion().track(apply_target_, dt, apply_speed_, apply_velocity_);
  } else {
    plant_.motion().stop(dt);
  }
  plant_.step(t_s, dt);
  if (next_pipe_at_s_ >= 0.0 && t_s >= next_pipe_at_s_) {
    plant_.present_next_pipe(t_s);
    next_pipe_at_s_ = -1.0;
    rec.events.push_back("pipe_presented:" + std::to_string(plant_.pipes().current_id()));
  }

  // 2. Sensors and supervision.
  enc_.record(t_s, plant_.true_joints());
  ScanContext ctx;
  ctx.t_s = t_s;
  ctx.dt_s = dt;
  ctx.vision = in;
  ctx.gate = sup_.update(t_s, in);
  ctx.encoders = enc_.read(std::isfinite(latch_s) ? std::min(latch_s, t_s) : t_s);
  ctx.gripper = plant_.gripper();
  ctx.grab = plant_.take_grab_outcome();
  ctx.motion_at_rest = plant_.motion().at_rest();
  if (ctx.grab) {
    rec.events.push_back(std::string(ctx.grab->caught ? "grab_ok:" : "grab_missed:") +
                         std::to_string(ctx.grab->pipe_id) + ":" + std::to_string(ctx.grab->miss_m));
    spdlog::info("grab of pipe {}: {} (true miss {:.1f} mm)", ctx.grab->pipe_id, ctx.grab->caught ? "caught" : "missed",
                 ctx.grab->miss_m * 1000.0);
  }

  // 3. The program, then the gate on its motion request.
  ProgramOutput out = program_->step(ctx);
  bool follow_now = false;
  if (out.motion != MotionKind::follow_vision || !ctx.gate.usable) {
    recent_sp_.clear();
    apply_velocity_ = {0.0, 0.0, 0.0};
  }
  switch (out.motion) {
    case MotionKind::hold:
      apply_ = Apply::stop;
      break;
    case MotionKind::move_to:
      apply_ = Apply::track;
      apply_target_ = out.target;
      apply_speed_ = out.speed_fraction;
      break;
    case MotionKind::follow_vision:
      if (ctx.gate.usable) {
        const Joints& sp = in.setpoint;
        // The set-points' own velocity over the last results (about 100 ms:
        // the scan's 10 ms arrival quantisation is a few per cent of that).
        if (recent_sp_.empty() || in.result_counter != last_result_) {
          recent_sp_.push_back({t_s, sp});
          last_result_ = in.result_counter;
          while (recent_sp_.size() > 4 || (recent_sp_.size() > 1 && t_s - recent_sp_.front().t_s > 0.25))
            recent_sp_.pop_front();
        }
        // No new result for 100 ms (three frames): the pipe's motion is not
        // known any more, so the axis only closes on the last set-point.
        apply_velocity_ = {0.0, 0.0, 0.0};
        if (recent_sp_.size() >= 3 && t_s - recent_sp_.back().t_s < 0.1) {
          const SetpointSample& a = recent_sp_.front();
          const SetpointSample& b = recent_sp_.back();
          const double span = b.t_s - a.t_s;
          if (span > 0.03) {
            apply_velocity_ = {out.follow[0] ? (b.q.theta1_rad - a.q.theta1_rad) / span : 0.0,
                               out.follow[1] ? (b.q.d2_m - a.q.d2_m) / span : 0.0,
                               out.follow[2] ? (b.q.theta3_rad - a.q.theta3_rad) / span : 0.0};
          }
        }
        apply_target_ = {out.follow[0] ? sp.theta1_rad : out.target.theta1_rad,
                         out.follow[1] ? sp.d2_m : out.target.d2_m, out.follow[2] ? sp.theta3_rad : out.target.theta3_rad};
        apply_ = Apply::track;
        apply_speed_ = out.speed_fraction;
        follow_now = true;
      } else {
        // Controlled stop (decelerate at max acceleration); latched until a
        // result newer than the one at the stop arrives.
        apply_ = Apply::stop;
        if (followed_last_scan_) {
          sup_.latch_stop();
          ++n_.safety_stops;
          rec.events.push_back(std::string("safety_stop:") + to_string(ctx.gate.reason));
          spdlog::warn("controlled stop in {}/{}: {}", program_->name(), program_->state_name(),
                       to_string(ctx.gate.reason));
        }
      }
      break;
  }
  if (follow_now && !followed_last_scan_ && n_.safety_stops > 0 && out.motion == MotionKind::follow_vision) {
    rec.events.push_back("resume");
  }
  followed_last_scan_ = follow_now;

  if (out.close_gripper) {
    if (*out.close_gripper) {
      plant_.close_gripper(t_s);
    } else {
      const bool had = plant_.holding_pipe();
      plant_.open_gripper(t_s);
      if (had) rec.events.push_back("pipe_released");
    }
  }
  if (out.grab_attempt) {
    ++n_.grabs_attempted;
    rec.events.push_back("grab_attempt");
  }
  if (out.led_tool) plant_.mount_led_tool(*out.led_tool);
  if (out.leds) plant_.set_leds(*out.leds);
  if (out.lift_fraction) plant_.set_lift(*out.lift_fraction * plant_.pipes().spec().racked_clear_m);
  if (out.pipe_racked) {
    ++n_.pipes_racked;
    next_pipe_at_s_ = t_s + spec_.tripout.present_delay_s + spec_.tripout.gripper_open_s;
    rec.events.push_back("pipe_racked");
  }
  if (ctx.grab && ctx.grab->caught) ++n_.grabs_succeeded;

  // 4. Outputs.
  PlcOutputs o;
  o.plc_heartbeat = ++heartbeat_;
  o.encoder = ctx.encoders.joints;
  o.encoder_counter = ctx.encoders.counter;
  // The PLC knows when its scan latched the encoders (its cycle's nominal
  // start), not when they measured (their latency and its jitter are
  // theirs): encoder_time is the latch on the PLC's clock.
  o.encoder_time_s = ctx.encoders.read_time_s;
  o.command = out.command;
  o.command_seq = out.command_seq;
  o.gripper_height_m = 0.0;
  o.reference_pose = out.reference_pose;

  rec.ctx = std::move(ctx);
  rec.out = out;
  rec.moving_on_vision = follow_now;
  rec.commanded = apply_target_;
  rec.motion_mode = plant_.motion().mode();
  last_ = std::move(rec);
  t_prev_ = t_s;
  return o;
}

}  // namespace tdh::sim::plc
