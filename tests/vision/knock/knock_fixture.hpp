#pragma once
// Rendered stereo pairs for the knock cue: a world (the default one or a
// field scenario), its calibrated model taken from the rig as built, and the
// same scene rendered through a rig whose one camera has been turned.
#include "tdh/sim/pipes.hpp"
#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/sim/world_state.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <cmath>
#include <random>
#include <string>

namespace tdh::vision::knock_testing {

// The refined model of the rig as calibrated: what the box holds.
inline StereoModel calibrated_model(const sim::World& w) {
  StereoModel m;
  m.method = ModelMethod::refined;
  m.image = w.rig.image;
  m.left = w.rig.left;
  m.right = w.rig.right;
  return m;
}

// The world after a knock: `axis` 0 tilt (about x), 1 pan (about y), 2 roll
// (about z) of the left or the right camera, by `deg` on top of the rig's
// own misalignment.
inline sim::World knocked(sim::World w, bool right_camera, int axis, double deg) {
  sim::CameraSpec& c = right_camera ? w.rig_spec.right : w.rig_spec.left;
  c.misalign_deg[axis] += deg;
  w.rig = sim::build_rig(w.rig_spec);
  return w;
}

// A pipe hanging through the gripper plane at (x0, y0) with the default
// world's racked clutter, the torso at theta1.
inline sim::WorldState pipe_scene(double theta1_rad, double x0, double y0, double tilt_x, double tilt_y) {
  sim::WorldState s;
  s.true_joints.theta1_rad = theta1_rad;
  sim::PipeState p;
  p.segment.axis_dir = Vec3(std::tan(tilt_x), std::tan(tilt_y), 1.0).normalized();
  p.segment.length_m = 8.0;
  p.segment.bottom_m = Vec3(x0, y0, 0.0) - 3.0 / p.segment.axis_dir.z() * p.segment.axis_dir;
  p.grab_point_m = Vec3(x0, y0, 0.0);
  s.pipes.push_back(p);
  s.racked = sim::default_pipes().clutter.racked;
  for (const sim::ClutterPipe& c : sim::default_racked_pipes()) s.racked.push_back(c);
  return s;
}

// A random pose of the well-centre area (the default scenario's pipe range,
// widened) with the torso anywhere in the validation range.
inline sim::WorldState random_scene(const sim::World& w, std::mt19937& rng) {
  std::uniform_real_distribution<double> x(-0.35, 0.35), y(1.55, 1.95), tilt(-0.03, 0.03),
      t1(w.validation.theta1_rad[0], w.validation.theta1_rad[1]);
  const double theta1 = t1(rng), x0 = x(rng), y0 = y(rng), tx = tilt(rng), ty = tilt(rng);
  return pipe_scene(theta1, x0, y0, tx, ty);
}

inline std::string scenario(const std::string& name) {
  return std::string(TDH_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml";
}

}  // namespace tdh::vision::knock_testing
