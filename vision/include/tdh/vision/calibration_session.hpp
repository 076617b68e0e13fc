#pragma once
// The in-situ calibration as a state machine driven by the PLC's commands
// (thesis 3.6.2): the robot sweeps the LED tool through the workspace while
// the box pairs LED image points with the LED positions that forward
// kinematics gives for the encoder values at each frame's capture time.
//
//   idle/accepted/rejected/aborted --START--> collecting --DONE--> solving
//   solving --> completed (result pending, figures known) | failed (figures when any)
//   completed --ACCEPT--> accepted     completed/failed --REJECT--> rejected
//   ABORT from any state --> aborted (a running solve's result is discarded)
//
// Fit frames are fed to the solver as they arrive, so the linear solves use
// the iterative least squares of thesis 3.3.3 (O(1) memory); every sample is
// also kept, because the robust refined solve and the accuracy test need
// them and because they are saved for an offline re-solve with tdh-calib.
// A fraction of the frames, interleaved through the sweep, is held out for
// the automatic accuracy test (thesis 6.2.1), so it covers the same volume.
//
// The solver itself is an interface: the service implements it on top of the
// calibration solvers (DLT, SDLT, refined). Solving can take long, so it runs
// as a job the caller may execute on another thread; the session only hands
// out the job and takes back its outcome.
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace tdh::vision {

// One LED seen by both cameras, with its position from forward kinematics.
struct CalibrationPoint {
  Vec3 torso_m = Vec3::Zero();  // LED position in {1}
  Vec3 base_m = Vec3::Zero();   // the same in {0}
  Vec2 left_px = Vec2::Zero();  // observed (distorted) pixels
  Vec2 right_px = Vec2::Zero();
  Joints joints;                // encoder values interpolated at the capture time
  double time_s = 0.0;          // capture time
  std::uint32_t frame = 0;      // frame index within the session
  int led = 0;                  // index into led_heights_m
  bool holdout = false;         // reserved for the accuracy test
};

enum class CalibrationFailure : std::uint8_t {
  none = 0,
  too_few_samples,  // DONE before min_fit_frames
  solver_failed,    // a solve did not converge or was degenerate
  accuracy,         // the accuracy test's mean error is above max_mae_m
  aborted,
  // Surveyed reference points that the corrected model's images contradict
  // beyond the stated bound (a mistyped coordinate).
  reference_refused,
};
const char* to_string(CalibrationFailure f);

// One held-out sample of the accuracy test (thesis 6.2.1): where the LED
// was by the model's knowledge ({0}), the error of its triangulation, and
// whether the test left it out as a failed measurement.
struct HeldOutError {
  Vec3 p0 = Vec3::Zero();
  Vec3 error_m = Vec3::Zero();  // estimate - known position
  double ed_m = 0.0;
  bool left_out = false;
};

struct CalibrationOutcome {
  CalibrationFailure failure = CalibrationFailure::none;
  std::string message;              // for the log
  std::optional<StereoModel> model; // the model to install (the refined one when it converged)
  std::optional<ModelFigures> dlt;  // figures of each method that was solved
  std::optional<ModelFigures> sdlt;
  std::optional<ModelFigures> refined;
  // The accuracy test of `model`, sample by sample (the error map of the
  // operator's view); the samples that could not be triangulated are not in it.
  std::vector<HeldOutError> holdout_errors;
  // Which candidate was proposed and why (vision/model_choice.hpp: "refined",
  // "refined_arm", "sdlt", "dlt"; "+reference" when the sweep's positions were
  // corrected by a surveyed arm error), and the arm model it carries: the
  // in-situ term's uncertainty (its jackknife standard error over the blocks
  // of the sweep, times the sweep's retraction span: m at full retraction;
  // NaN without an arm term), or the surveyed polynomial, whose uncertainty
  // is its leave-one-pose-out prediction RMS.
  std::string choice, choice_reason;
  double arm_uncertainty_m = std::numeric_limits<double>::quiet_NaN();
  std::optional<ArmPolynomial> arm_poly;
  bool ok() const { return failure == CalibrationFailure::none && model.has_value(); }
  // The figures of the model to install (or the best available on failure).
  std::optional<ModelFigures> headline() const;
};

class CalibrationSolver {
 public:
  virtual ~CalibrationSolver() = default;
  // A fit sample, as it arrives (the linear accumulators).
  virtual void add(const CalibrationPoint& p) = 0;
  // Solves and runs the accuracy test on the held-out points.
  virtual CalibrationOutcome solve(const std::vector<CalibrationPoint>& fit,
                                   const std::vector<CalibrationPoint>& holdout) = 0;
};
using CalibrationSolverFactory = std::function<std::unique_ptr<CalibrationSolver>()>;

struct CalibrationSessionConfig {
  TdhGeometry geometry;
  std::vector<double> led_heights_m{0.085, 0.185, 0.285, 0.385};
  double holdout_fraction = 0.4;  // thesis 6.2.1 held 3000 of 7500 frames
  long target_frames = 1500;      // 100 % progress
  long max_frames = 20000;        // more are ignored (bounds the memory)
  long min_fit_frames = 60;       // DONE earlier fails with too_few_samples
  double max_mae_m = 0.03;        // accuracy test: a larger mean error fails the calibration
};

enum class CalibrationState : std::uint8_t {
  idle = 0,
  collecting,
  solving,
  completed,  // result pending: ACCEPT or REJECT
  failed,
  accepted,
  rejected,
  aborted,
};
const char* to_string(CalibrationState s);

enum class CommandResult : std::uint8_t {
  ok = 0,
  wrong_state,  // the command does not apply in this state
};

enum class FrameVerdict : std::uint8_t {
  used = 0,
  not_collecting,
  wrong_led_count,  // not exactly one detection per LED in each image
  full,             // max_frames reached
  bad_joints,
};

struct CalibrationProgress {
  long frames = 0;          // frames used
  long fit_frames = 0;
  long holdout_frames = 0;
  long rejected_frames = 0; // frames with the wrong number of LEDs
  int percent = 0;          // of target_frames, 0..100
};

struct SolveJob {
  std::uint64_t id = 0;
  std::shared_ptr<CalibrationSolver> solver;
  std::shared_ptr<const std::vector<CalibrationPoint>> fit;
  std::shared_ptr<const std::vector<CalibrationPoint>> holdout;
  CalibrationOutcome run() const { return solver->solve(*fit, *holdout); }
};

class CalibrationSession {
 public:
  CalibrationSession(CalibrationSessionConfig cfg, CalibrationSolverFactory factory);

  CommandResult start();
  CommandResult done();    // collecting -> solving (or failed: too few samples)
  CommandResult accept();  // completed -> accepted; call after the model is installed
  CommandResult reject();
  CommandResult abort();

  // A frame's LED detections (any order) and the joints at its capture time.
  // The LEDs are on a vertical bar, so in each image they are ordered by
  // image y: the top one is the highest LED.
  FrameVerdict add_frame(double capture_time_s, const Joints& q, std::span<const Vec2> left_px,
                         std::span<const Vec2> right_px);

  // A new proposal from the same sweep (the surveyed arm error re-solved
  // it, off the session's own solve): from completed, accepted or rejected
  // the outcome replaces the last one and the session awaits ACCEPT again.
  // wrong_state in the other states, or when the outcome is not ok().
  CommandResult propose(CalibrationOutcome outcome);

  // In state solving: the job to run (once; nullopt afterwards or in other states).
  std::optional<SolveJob> take_job();
  // The job's outcome; ignored when the job is stale (aborted meanwhile).
  void finish(std::uint64_t job_id, CalibrationOutcome outcome);

  CalibrationState state() const { return state_; }
  const CalibrationProgress& progress() const { return progress_; }
  const std::optional<CalibrationOutcome>& outcome() const { return outcome_; }
  // The model waiting for ACCEPT, when completed.
  const StereoModel* pending_model() const;
  // Every sample of the last session (fit and held out, in arrival order).
  const std::vector<CalibrationPoint>& samples() const { return samples_; }
  const CalibrationSessionConfig& config() const { return cfg_; }

 private:
  CalibrationSessionConfig cfg_;
  CalibrationSolverFactory factory_;
  CalibrationState state_ = CalibrationState::idle;
  std::shared_ptr<CalibrationSolver> solver_;
  std::vector<CalibrationPoint> samples_;
  CalibrationProgress progress_;
  std::optional<CalibrationOutcome> outcome_;
  std::uint64_t job_id_ = 0;
  bool job_taken_ = false;
  std::vector<std::size_t> order_;  // scratch: LED order by height
};

}  // namespace tdh::vision
