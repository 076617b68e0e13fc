// The in-situ calibration path of the service without processes: a sweep of
// the default world's LED tool, seen by its true cameras with detection
// noise and arm sag, goes through the session (pairing with forward
// kinematics, hold-out) and the real solvers, and must reach the accuracy
// the calibration issue asks of the refined model.
#include "tdh/service/calibration_solver.hpp"

#include "tdh/sim/world.hpp"

#include <gtest/gtest.h>

#include <random>

namespace tdh::service {
namespace {

vision::CalibrationSession make_session(const sim::World& w, vision::CalibrationSessionConfig cfg) {
  cfg.geometry = w.robot.geometry;
  cfg.led_heights_m = w.tool.led_heights_m;
  const vision::ImageSize image = w.rig.image;
  return vision::CalibrationSession(cfg, [image] { return std::make_unique<StereoCalibrationSolver>(image); });
}

// Feeds a raster sweep over the calibration sector (thesis 3.6.2).
void sweep(const sim::World& w, vision::CalibrationSession& s, int frames, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> px(0.0, w.noise.pixel_sigma_px);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int k = 0; k < frames; ++k) {
    vision::Joints q;
    q.theta1_rad = w.sweep.theta1_rad;
    q.d2_m = w.sweep.d2_m[0] + u(rng) * (w.sweep.d2_m[1] - w.sweep.d2_m[0]);
    q.theta3_rad = w.sweep.theta3_rad[0] + u(rng) * (w.sweep.theta3_rad[1] - w.sweep.theta3_rad[0]);
    std::vector<vision::Vec2> l, r;
    for (const vision::Vec3& p0 : sim::true_led_points(w.robot, w.tool, q)) {
      const vision::Vec3 p1 = vision::base_to_torso(q.theta1_rad, p0);
      auto a = vision::project(w.rig.left, p1);
      auto b = vision::project(w.rig.right, p1);
      ASSERT_TRUE(a && b);
      l.push_back(*a + vision::Vec2(px(rng), px(rng)));
      r.push_back(*b + vision::Vec2(px(rng), px(rng)));
    }
    ASSERT_EQ(s.add_frame(k / 30.0, q, l, r), vision::FrameVerdict::used);
  }
}

TEST(StereoCalibrationSolver, CalibratesFromNoModelToCentimetreAccuracy) {
  const sim::World w = sim::default_world();
  vision::CalibrationSessionConfig cfg;
  cfg.target_frames = 600;
  auto s = make_session(w, cfg);
  ASSERT_EQ(s.start(), vision::CommandResult::ok);
  sweep(w, s, 600, 11);
  ASSERT_EQ(s.done(), vision::CommandResult::ok);
  auto job = s.take_job();
  ASSERT_TRUE(job);
  s.finish(job->id, job->run());
  ASSERT_EQ(s.state(), vision::CalibrationState::completed) << s.outcome()->message;
  const auto& o = *s.outcome();
  ASSERT_TRUE(o.dlt && o.sdlt && o.refined);
  EXPECT_EQ(o.model->method, vision::ModelMethod::refined);
  // 240 held-out frames x 4 LEDs.
  EXPECT_EQ(o.refined->holdout_samples, 960);
  // Arm sag (1 cm at d2 min) dominates; the thesis reached 1.9 cm mean over a larger area.
  EXPECT_LT(o.refined->mae_ed_m, 0.01);
  EXPECT_LT(o.refined->max_ed_m, 0.03);
  EXPECT_LT(o.refined->rms_reproj_px, 1.0);
  EXPECT_GT(o.dlt->mae_ed_m, 0.0);
  EXPECT_NEAR(rms_ed_m(*o.refined), std::hypot(o.refined->mae_ed_m, o.refined->std_ed_m), 1e-15);
}

TEST(StereoCalibrationSolver, FailsCleanlyOnADegenerateSweep) {
  // Every frame at the same pose: the LEDs span one vertical line, no volume.
  const sim::World w = sim::default_world();
  vision::CalibrationSessionConfig cfg;
  cfg.min_fit_frames = 10;
  auto s = make_session(w, cfg);
  s.start();
  const vision::Joints q{0.0, 0.8, -1.5707963};
  std::vector<vision::Vec2> l, r;
  for (const auto& p0 : sim::nominal_led_points(w.robot, w.tool, q)) {
    l.push_back(*vision::project(w.rig.left, vision::base_to_torso(0.0, p0)));
    r.push_back(*vision::project(w.rig.right, vision::base_to_torso(0.0, p0)));
  }
  for (int k = 0; k < 50; ++k) s.add_frame(k, q, l, r);
  s.done();
  auto job = s.take_job();
  s.finish(job->id, job->run());
  EXPECT_EQ(s.state(), vision::CalibrationState::failed);
  EXPECT_EQ(s.pending_model(), nullptr);
}

}  // namespace
}  // namespace tdh::service
