#include "tdh/vision/calibration_session.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace tdh::vision {
namespace {

// A solver that records what the session fed it and returns figures set by
// the test (the real solvers are tested with the calibration code; here the
// subject is the session's pairing, bookkeeping and states).
struct RecordingSolver : CalibrationSolver {
  std::vector<CalibrationPoint>* added;
  double mae_m;
  bool fail;
  RecordingSolver(std::vector<CalibrationPoint>* a, double mae, bool f) : added(a), mae_m(mae), fail(f) {}
  void add(const CalibrationPoint& p) override { added->push_back(p); }
  CalibrationOutcome solve(const std::vector<CalibrationPoint>& fit,
                           const std::vector<CalibrationPoint>& holdout) override {
    CalibrationOutcome o;
    if (fail) {
      o.failure = CalibrationFailure::solver_failed;
      return o;
    }
    StereoModel m;
    m.method = ModelMethod::refined;
    ModelFigures f;
    f.samples = static_cast<long>(fit.size());
    f.holdout_samples = static_cast<long>(holdout.size());
    f.mae_ed_m = mae_m;
    m.figures = f;
    o.refined = f;
    o.dlt = f;
    o.model = m;
    return o;
  }
};

struct Fixture : ::testing::Test {
  std::vector<CalibrationPoint> added;
  double mae_m = 0.01;
  bool fail = false;
  CalibrationSessionConfig cfg() {
    CalibrationSessionConfig c;
    c.target_frames = 100;
    c.min_fit_frames = 10;
    c.holdout_fraction = 0.4;
    return c;
  }
  CalibrationSession make(CalibrationSessionConfig c) {
    return CalibrationSession(c, [this] { return std::make_unique<RecordingSolver>(&added, mae_m, fail); });
  }
  // LEDs given bottom-up (largest image y first) to check the session sorts them.
  static std::vector<Vec2> leds(double x) { return {{x, 400}, {x, 300}, {x, 200}, {x, 100}}; }
};

TEST_F(Fixture, PairsLedsWithForwardKinematicsByHeight) {
  auto s = make(cfg());
  ASSERT_EQ(s.start(), CommandResult::ok);
  const Joints q{0.0, 0.8, -1.5};
  const auto l = leds(100), r = leds(300);
  ASSERT_EQ(s.add_frame(2.5, q, l, r), FrameVerdict::used);
  ASSERT_EQ(s.samples().size(), 4u);
  const Vec3 grip = forward(TdhGeometry{}, q);
  for (const auto& p : s.samples()) {
    // image y 100 (top) is the highest LED, 0.385 m
    const double expected_h = cfg().led_heights_m[static_cast<std::size_t>(p.led)];
    EXPECT_NEAR(p.base_m.z(), expected_h, 1e-12);
    EXPECT_NEAR(p.base_m.x(), grip.x(), 1e-12);
    EXPECT_TRUE(p.torso_m.isApprox(base_to_torso(0.0, p.base_m)));
    EXPECT_DOUBLE_EQ(p.time_s, 2.5);
  }
  EXPECT_NEAR(s.samples()[0].left_px.y(), 100.0, 1e-12);
  EXPECT_EQ(s.samples()[0].led, 3);  // highest LED first
  EXPECT_NEAR(s.samples()[3].right_px.y(), 400.0, 1e-12);
  EXPECT_EQ(s.samples()[3].led, 0);
}

TEST_F(Fixture, TurnsLedPositionsIntoTheTorsoFrameWithTheEncoderTheta1) {
  auto s = make(cfg());
  s.start();
  const Joints q{0.3, 0.9, -1.2};
  s.add_frame(0.0, q, leds(1), leds(2));
  const auto& p = s.samples().front();
  EXPECT_TRUE(torso_to_base(0.3, p.torso_m).isApprox(p.base_m, 1e-12));
  EXPECT_FALSE(p.torso_m.isApprox(base_to_torso(0.0, p.base_m), 1e-3));
}

TEST_F(Fixture, HoldsOutAnInterleavedFractionAndReportsProgress) {
  auto s = make(cfg());
  s.start();
  for (int k = 0; k < 50; ++k) s.add_frame(k * 0.03, Joints{0.0, 0.6 + 0.01 * k, -1.5}, leds(k), leds(k + 1));
  EXPECT_EQ(s.progress().frames, 50);
  EXPECT_EQ(s.progress().holdout_frames, 20);
  EXPECT_EQ(s.progress().fit_frames, 30);
  EXPECT_EQ(s.progress().percent, 50);
  EXPECT_EQ(added.size(), 30u * 4u);  // only fit frames go to the accumulators
  for (const auto& p : added) EXPECT_FALSE(p.holdout);
  // Interleaved: the first ten frames already hold out four.
  int early = 0;
  for (const auto& p : s.samples())
    if (p.frame < 10 && p.holdout) ++early;
  EXPECT_EQ(early, 4 * 4);
}

TEST_F(Fixture, RejectsFramesWithoutOneDetectionPerLed) {
  auto s = make(cfg());
  EXPECT_EQ(s.add_frame(0, Joints{}, leds(1), leds(1)), FrameVerdict::not_collecting);
  s.start();
  std::vector<Vec2> three{{1, 1}, {1, 2}, {1, 3}};
  EXPECT_EQ(s.add_frame(0, Joints{}, three, leds(1)), FrameVerdict::wrong_led_count);
  EXPECT_EQ(s.progress().rejected_frames, 1);
  EXPECT_EQ(s.progress().frames, 0);
}

TEST_F(Fixture, CompletesAndIsAcceptedOnlyAfterASolve) {
  auto s = make(cfg());
  EXPECT_EQ(s.done(), CommandResult::wrong_state);
  EXPECT_EQ(s.accept(), CommandResult::wrong_state);
  s.start();
  EXPECT_EQ(s.start(), CommandResult::wrong_state);
  for (int k = 0; k < 40; ++k) s.add_frame(k, Joints{0, 0.7, -1.5}, leds(k), leds(k));
  ASSERT_EQ(s.done(), CommandResult::ok);
  EXPECT_EQ(s.state(), CalibrationState::solving);
  EXPECT_EQ(s.add_frame(99, Joints{}, leds(1), leds(1)), FrameVerdict::not_collecting);
  auto job = s.take_job();
  ASSERT_TRUE(job.has_value());
  EXPECT_FALSE(s.take_job().has_value());
  EXPECT_EQ(job->fit->size(), 24u * 4u);
  EXPECT_EQ(job->holdout->size(), 16u * 4u);
  s.finish(job->id, job->run());
  ASSERT_EQ(s.state(), CalibrationState::completed);
  ASSERT_NE(s.pending_model(), nullptr);
  EXPECT_EQ(s.outcome()->headline()->holdout_samples, 64);
  EXPECT_EQ(s.accept(), CommandResult::ok);
  EXPECT_EQ(s.state(), CalibrationState::accepted);
  EXPECT_EQ(s.pending_model(), nullptr);
  EXPECT_EQ(s.start(), CommandResult::ok);  // a new calibration may follow
  EXPECT_TRUE(s.samples().empty());
}

TEST_F(Fixture, FailsWhenTheAccuracyTestIsOutOfTolerance) {
  mae_m = 0.05;
  auto s = make(cfg());
  s.start();
  for (int k = 0; k < 40; ++k) s.add_frame(k, Joints{0, 0.7, -1.5}, leds(k), leds(k));
  s.done();
  auto job = s.take_job();
  s.finish(job->id, job->run());
  EXPECT_EQ(s.state(), CalibrationState::failed);
  EXPECT_EQ(s.outcome()->failure, CalibrationFailure::accuracy);
  EXPECT_NEAR(s.outcome()->headline()->mae_ed_m, 0.05, 1e-12);  // the figures still reach the PLC
  EXPECT_EQ(s.pending_model(), nullptr);
  EXPECT_EQ(s.accept(), CommandResult::wrong_state);
  EXPECT_EQ(s.reject(), CommandResult::ok);
}

TEST_F(Fixture, FailsWithTooFewSamplesOrASolverFailure) {
  auto s = make(cfg());
  s.start();
  for (int k = 0; k < 5; ++k) s.add_frame(k, Joints{0, 0.7, -1.5}, leds(k), leds(k));
  s.done();
  EXPECT_EQ(s.state(), CalibrationState::failed);
  EXPECT_EQ(s.outcome()->failure, CalibrationFailure::too_few_samples);
  fail = true;
  s.start();
  for (int k = 0; k < 40; ++k) s.add_frame(k, Joints{0, 0.7, -1.5}, leds(k), leds(k));
  s.done();
  auto job = s.take_job();
  s.finish(job->id, job->run());
  EXPECT_EQ(s.state(), CalibrationState::failed);
  EXPECT_EQ(s.outcome()->failure, CalibrationFailure::solver_failed);
}

TEST_F(Fixture, AbortDiscardsARunningSolve) {
  auto s = make(cfg());
  s.start();
  for (int k = 0; k < 40; ++k) s.add_frame(k, Joints{0, 0.7, -1.5}, leds(k), leds(k));
  s.done();
  auto job = s.take_job();
  EXPECT_EQ(s.abort(), CommandResult::ok);
  EXPECT_EQ(s.state(), CalibrationState::aborted);
  s.finish(job->id, job->run());  // the worker finishes late
  EXPECT_EQ(s.state(), CalibrationState::aborted);
  EXPECT_EQ(s.outcome()->failure, CalibrationFailure::aborted);
  EXPECT_EQ(s.pending_model(), nullptr);
  EXPECT_EQ(s.abort(), CommandResult::ok);  // abort is always accepted
}

}  // namespace
}  // namespace tdh::vision
