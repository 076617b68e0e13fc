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

// The sweep as the PLC runs it: rows of constant d2, theta3 end to end in
// alternating directions (thesis 3.6.2), so the choice's blocks are rows.
void raster(const sim::World& w, vision::CalibrationSession& s, int rows, int per_row, unsigned seed,
            const sim::RobotSpec& robot) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> px(0.0, w.noise.pixel_sigma_px);
  int k = 0;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < per_row; ++j) {
      const double f = static_cast<double>(i % 2 == 0 ? j : per_row - 1 - j) / (per_row - 1);
      vision::Joints q;
      q.theta1_rad = w.sweep.theta1_rad;
      q.d2_m = w.sweep.d2_m[0] + (w.sweep.d2_m[1] - w.sweep.d2_m[0]) * i / (rows - 1);
      q.theta3_rad = w.sweep.theta3_rad[0] + f * (w.sweep.theta3_rad[1] - w.sweep.theta3_rad[0]);
      std::vector<vision::Vec2> l, r;
      for (const vision::Vec3& p0 : sim::true_led_points(robot, w.tool, q)) {
        const vision::Vec3 p1 = vision::base_to_torso(q.theta1_rad, p0);
        auto a = vision::project(w.rig.left, p1);
        auto b = vision::project(w.rig.right, p1);
        ASSERT_TRUE(a && b);
        l.push_back(*a + vision::Vec2(px(rng), px(rng)));
        r.push_back(*b + vision::Vec2(px(rng), px(rng)));
      }
      ASSERT_EQ(s.add_frame(k++ / 30.0, q, l, r), vision::FrameVerdict::used);
    }
  }
}

vision::CalibrationOutcome solve_raster(const sim::World& w, const sim::RobotSpec& robot) {
  vision::CalibrationSessionConfig cfg;
  cfg.geometry = w.robot.geometry;
  cfg.led_heights_m = w.tool.led_heights_m;
  cfg.target_frames = 700;
  vision::RefineOptions ro;  // as the service's: the arm term, no sag at the joint's full extension
  ro.estimate_arm_sag = true;
  ro.arm_sag_reference_d2_m = w.robot.geometry.limits.d2_max_m;
  const vision::ImageSize image = w.rig.image;
  vision::CalibrationSession s(cfg, [image, ro] { return std::make_unique<StereoCalibrationSolver>(image, ro); });
  EXPECT_EQ(s.start(), vision::CommandResult::ok);
  raster(w, s, 7, 100, 5, robot);
  EXPECT_EQ(s.done(), vision::CommandResult::ok);
  auto job = s.take_job();
  EXPECT_TRUE(job);
  s.finish(job->id, job->run());
  EXPECT_EQ(s.state(), vision::CalibrationState::completed) << s.outcome()->message;
  return *s.outcome();
}

// The service proposes the candidate the block-wise evidence favours, as
// `tdh-calib solve --method auto` does: on the default world (a drop linear
// in the retraction, 1 cm at full retraction) the refined model with the arm
// term, whose drop comes out within its stated uncertainty of the truth; on
// an arm without error the term is set aside as not measured. The choice and
// its reason are in the outcome, for the model file and the journal.
TEST(StereoCalibrationSolver, ProposesTheCandidateTheEvidenceFavours) {
  const sim::World w = sim::default_world();
  ASSERT_EQ(w.robot.arm_error.shape, sim::ArmErrorShape::sag_retraction);
  const vision::CalibrationOutcome o = solve_raster(w, w.robot);
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o.choice, "refined_arm");
  EXPECT_NE(o.choice_reason.find("held-out error"), std::string::npos) << o.choice_reason;
  ASSERT_TRUE(o.model->arm_sag);
  // The true drop: 10 mm at d2_min, zero at d2_max.
  const auto& lim = w.robot.geometry.limits;
  const double true_per_m = w.robot.arm_error.size_m / (lim.d2_max_m - lim.d2_min_m);
  EXPECT_NEAR(o.model->arm_sag->drop_per_m, true_per_m, 0.15 * true_per_m);
  ASSERT_TRUE(std::isfinite(o.arm_uncertainty_m));
  EXPECT_GT(o.arm_uncertainty_m, 0.0);
  EXPECT_LT(o.arm_uncertainty_m, 0.002);
  EXPECT_FALSE(o.arm_poly);

  sim::RobotSpec straight = w.robot;
  straight.arm_error.size_m = 0.0;
  const vision::CalibrationOutcome n = solve_raster(w, straight);
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(n.choice, "refined") << n.choice_reason;
  EXPECT_FALSE(n.model->arm_sag);
  EXPECT_FALSE(std::isfinite(n.arm_uncertainty_m));
  EXPECT_NE(n.choice_reason.find("refined_arm set aside"), std::string::npos) << n.choice_reason;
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
