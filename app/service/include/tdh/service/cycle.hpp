#pragma once
// The service's control cycle, in the shape of a motion generator's cycle
// call (Ruckig's update(input, output)): plain data in, plain data out,
// errors as values. No files, sockets, threads, clocks or logging here;
// the runner (service.cpp) does that I/O around it, so every status bit,
// fault code, command and calibration phase can be driven with numbers
// (tests/service/cycle_test.cpp).
//
// One pass of the runner:
//   1. cycle.add_encoders(readings)      the encoder writes the fieldbus received
//   2. task = cycle.task_for(t, holding) what to detect in the frame captured at t:
//                                        the pipe (with theta1 at t and h0) or the LEDs
//   3. the runner runs that detector on the images
//   4. cycle.update(input, output)       the frame's detection, the holding snapshot,
//                                        the workers' completions and the time in;
//                                        register values, status, fault and actions out
//   5. the runner writes output's registers (write_registers) and does its actions
//      (install a model, start a solve, build a pipe locator, save samples, log)
// Steps 1-2 come before the detector because theta1 at the capture instant
// (thesis eq. 4-1) comes from the encoder history the cycle owns.
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/service/frame_source.hpp"
#include "tdh/service/reference_step.hpp"
#include "tdh/service/service_config.hpp"
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/drift_monitor.hpp"
#include "tdh/vision/encoder_clock.hpp"
#include "tdh/vision/encoder_history.hpp"
#include "tdh/vision/epipolar_monitor.hpp"
#include "tdh/vision/gripper_marker.hpp"
#include "tdh/vision/kalman.hpp"
#include "tdh/vision/refine.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/stereo_consistency.hpp"
#include "tdh/vision/stereo_model.hpp"
#include "tdh/vision/triangulation.hpp"

#include <spdlog/common.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tdh::service {

// ---- input ----

// One write of the encoder registers as a fieldbus received it.
struct EncoderReading {
  double rx_time_s = 0.0;  // the box's clock at reception
  std::uint32_t counter = 0;
  vision::Joints joints;
  double plc_time_s = NAN;  // the PLC's clock of the sample (encoder_time), NaN when not written
};

enum class DetectKind : std::uint8_t { none, pipe, leds };

// What the runner must detect in one frame (task_for).
struct FrameTask {
  DetectKind kind = DetectKind::none;
  double theta1_rad = 0.0;      // pipe: the torso angle at the capture instant
  double plane_height_m = 0.0;  // pipe: h0 of the gripper plane z0 = h0
  int expected_leds = 0;        // leds
  // The joints at the capture instant, when the encoder history has them
  // (the operator view and the image log show them; pipe detection uses theta1).
  bool joints_ok = false;
  vision::Joints joints;
  // pipe: the gripper marker is predicted in both images at `joints`
  // (health.marker): the runner checks it too (vision::check_marker, with
  // the frame's pipe, the active model, robot.geometry and health.marker).
  bool marker = false;
};

struct FrameInput {
  double capture_time_s = 0.0;
  vision::ImageSize image;
  // Per camera, from the driver (the ring's valid flags): a camera that
  // sent no image in this pair.
  bool left_ok = true, right_ok = true;
  // The cameras' serial numbers (empty: the source has none) and the
  // driver's dropped-image counts (GigE Vision).
  config::CameraSerials cameras;
  std::optional<std::uint64_t> images_unpaired, images_incomplete;
  std::optional<PipeObservation> pipe;  // the task was the pipe
  std::optional<LedObservation> leds;   // the task was the LEDs
  std::optional<vision::MarkerCheck> marker;  // the task asked for the gripper marker
  double processing_s = 0.0;            // the detection's duration (frame ready to detection done)
};

struct CycleInput {
  double now_s = 0.0;  // the box's clock (drivers::monotonic_s)
  std::shared_ptr<const plc::BlockSnapshot> holding;  // the PLC's registers; required
  bool camera_configured = true;    // a camera source exists (the `camera` section)
  std::optional<FrameInput> frame;  // a new pair this pass
  // Completions of the actions of earlier passes:
  std::optional<std::string> install_error;  // the model install finished: empty = written
  std::optional<std::pair<std::uint64_t, vision::CalibrationOutcome>> solve;  // a solve job finished
  // The scene check the runner ran on a worker (health.scene) finished:
  // its verdict on a pair of this model, or why it has none.
  std::optional<vision::StereoConsistency> scene;
  // The runner caught an exception (a detector, a worker): latched as
  // INTERNAL_ERROR until RESET_FAULTS.
  std::optional<std::string> internal_error;
  // The pipe locator the cycle asked for (CycleOutput::build_locator_m) is
  // built and in use from this pass's frame on: its diameter.
  std::optional<double> locator_built_m;
};

// ---- output ----

struct StatusBits {
  bool online = true;
  bool results_valid = false;
  bool camera_left_ok = false, camera_right_ok = false;
  bool calibrated = false;
  bool target_in_reach = false;  // only ever set with results_valid
  bool calibrating = false;
  bool calibration_done = false;
  bool calibration_failed = false;
  bool model_degraded = false;
  bool plc_link_ok = false;
  bool fault = false;
};

// The values of a new frame (published with it, kept in the registers until the next).
struct FrameValues {
  bool have_result = false;  // a grab point this frame
  vision::Vec3 grab_m = vision::Vec3::Zero();
  vision::Vec3 axis0 = vision::Vec3::UnitZ();
  vision::IkResult ik;
  double quality = 0.0;
  int stereo_points = 0;
  double fit_rms_m = 0.0;
  double capture_time_s = 0.0;
  double processing_s = 0.0;
  std::optional<std::uint64_t> images_unpaired, images_incomplete;  // the driver's counts
  // Image quality of the pair (the pipe task): band-to-deck contrast (-1:
  // not measured), each camera's exposure state, and the 3-D diameter of
  // the pipe the locator measured, the job's or another size (NaN: none).
  float contrast_dn = -1.0f;
  std::optional<std::array<vision::ExposureState, 2>> exposure;
  double measured_diameter_m = NAN;
};

struct CalibrationValues {
  plc::CalibPhase phase = plc::CalibPhase::idle;
  double samples = 0.0;
  double progress_percent = 0.0;
  std::optional<vision::ModelFigures> figures;  // the session's outcome, else the active model's
};

// The knock cues behind model_degraded: which flag, and each one's window
// median (NaN before it has one).
struct HealthValues {
  bool marker_left = false, marker_right = false, pipe_diameter = false, pipe_taper = false, scene = false,
       led_epipolar = false;
  double marker_left_px = NAN, marker_right_px = NAN;  // |found - predicted|
  double diameter_error = NAN;                         // measured / configured - 1
  double taper_per_m = NAN;
};

// Which model is active (camera_model, arm_model and its uncertainty) and
// the surveyed reference points' figures.
struct ModelValues {
  bool have_model = false;
  vision::ModelMethod method = vision::ModelMethod::refined;
  enum class Arm : std::uint8_t { none = 0, in_situ_sag = 1, surveyed = 2 } arm = Arm::none;
  double arm_uncertainty_m = NAN;     // NaN: none or not recorded
  double reference_accuracy_m = NAN;  // of the proposal, else of the active model; NaN: no survey
  double reference_pose_recorded = NAN;  // NaN: no reference step since start
};

enum class LogKind : std::uint8_t { line, change, repeat };
struct LogEvent {
  LogKind kind = LogKind::line;
  spdlog::level::level_enum level = spdlog::level::info;
  std::string key;   // change / repeat: the condition's name
  std::string text;  // line / repeat: the message; change: the new value
};

struct InstallAction {
  vision::StereoModel model;
  std::uint16_t seq = 0;
  // The camera pair the model belongs to, recorded in the file.
  config::CameraSerials cameras;
  // CONFIRM_CAMERAS: the active model rewritten with new serials, the file's
  // other notes (arm polynomial, choice) kept.
  bool keep_notes = false;
  // ACCEPT: the calibration's choice, its reason, the arm model's
  // uncertainty and the surveyed arm error, recorded in the file.
  config::ModelNotes notes;
};

// The raw samples of a session in the tdh-calib schema (fit and held out),
// for `tdh-calib solve --samples ... --holdout ...`.
struct SamplesAction {
  std::string fit_csv, holdout_csv;
  std::size_t samples = 0;
};

struct CycleOutput {
  double now_s = 0.0;
  plc::Handshake handshake{plc::HandshakeConfig{}};  // its registers at now_s (Handshake::write)
  StatusBits status;
  plc::FaultCode fault = plc::FaultCode::none;
  std::optional<FrameValues> frame;  // a frame was processed: its values
  CalibrationValues calibration;
  HealthValues health;
  ModelValues model;
  double pipe_diameter_m = 0.0;  // the diameter the pipe locator in use looks for (pipe_diameter_active)
  // Actions for the runner:
  std::optional<InstallAction> install;         // write this model to the store (ACCEPT)
  std::optional<vision::SolveJob> solve;        // run this solve on a worker (DONE)
  std::optional<SamplesAction> save_samples;    // write the session's samples
  std::optional<vision::StereoModel> activated;  // the model now in use: rebuild the pipe locator
  // The PLC asked for another pipe size (holding pipe_diameter): build a
  // locator for this diameter on a worker, with the active model, and
  // report it in CycleInput::locator_built_m once it is in use.
  std::optional<double> build_locator_m;
  std::vector<LogEvent> log;
};

enum class CycleResult : std::uint8_t {
  ok = 0,
  no_holding,      // input.holding is null: nothing done
  time_backwards,  // input.now_s is before the previous pass: nothing done
};
const char* to_string(CycleResult r);

// Writes the output's registers (the handshake's, the status bits, the
// fault code, the frame's values, the calibration's) into the input block.
void write_registers(const CycleOutput& out, plc::InputUpdate& u);

class Cycle {
 public:
  // `counter_bits`: the width of the contract's encoder_counter (16 or 32).
  // `model`: the model loaded at start (none: not calibrated);
  // `model_file_error`: the model file existed but could not be read;
  // `model_cameras`: the camera pair the model file records (empty: none).
  // `model_notes`: the model file's notes (its choice, the surveyed arm error).
  Cycle(const ServiceConfig& cfg, plc::HandshakeConfig handshake, int counter_bits,
        std::optional<vision::StereoModel> model, bool model_file_error, config::CameraSerials model_cameras = {},
        config::ModelNotes model_notes = {});

  void add_encoders(const std::vector<EncoderReading>& readings);
  FrameTask task_for(double capture_time_s, const plc::BlockSnapshot& holding) const;
  CycleResult update(const CycleInput& in, CycleOutput& out);

  // The survey of the reference step (calibration.reference.survey_file,
  // read by the runner at start); without one CALIB_REFERENCE is refused.
  void set_survey(std::vector<SurveyPose> poses);
  // The reference step (null: no survey).
  const ReferenceStep* reference() const { return reference_.get(); }

  // A model install is in flight for this command sequence (the runner
  // completes it before taking a newer command).
  std::optional<std::uint16_t> install_in_flight() const { return install_seq_; }

  const std::optional<vision::StereoModel>& model() const { return model_; }
  // The pair the active model belongs to, and whether other cameras deliver.
  const config::CameraSerials& model_cameras() const { return model_cameras_; }
  // The active model's notes: its choice and reason, the surveyed arm error.
  const config::ModelNotes& model_notes() const { return model_notes_; }
  bool camera_pair_changed() const { return pair_changed_; }
  vision::CalibrationState calibration_state() const { return session_->state(); }
  const vision::EpipolarStatus& epipolar() const { return epipolar_.status(); }
  const vision::DriftStatus& diameter() const { return diameter_.status(); }
  const vision::DriftStatus& taper() const { return taper_.status(); }
  const vision::EpipolarStatus& scene() const { return scene_.status(); }
  // The gripper marker's offset (found - predicted, px) per camera.
  const vision::DriftStatus& marker(vision::CameraSide side) const {
    return side == vision::CameraSide::left ? marker_left_.status() : marker_right_.status();
  }
  const vision::CalibrationSession& session() const { return *session_; }
  // The pipe diameter the locator in use looks for; the one the PLC asks
  // for (pipe_diameter, else detect.pipe.diameter_m), and whether a locator
  // for it is being built.
  double pipe_diameter_m() const { return pipe_diameter_m_; }
  double requested_pipe_diameter_m() const { return requested_diameter_m_; }
  std::optional<double> locator_in_flight() const { return locator_in_flight_m_; }

 private:
  std::unique_ptr<vision::CalibrationSession> make_session(const vision::CalibrationSessionConfig& sc);
  void activate(const vision::StereoModel& m, CycleOutput& out);
  void on_install_done(const std::string& error, CycleOutput& out);
  void on_solve_done(std::uint64_t id, vision::CalibrationOutcome outcome, CycleOutput& out);
  void handle_command(const plc::CommandRequest& req, double now_s, CycleOutput& out);
  void handle_reference(const plc::CommandRequest& req, CycleOutput& out);
  void feed_reference(const LedObservation& leds, const vision::EncoderAt& q, CycleOutput& out);
  void start_reference_solve(CycleOutput& out);
  void on_reference_solved(vision::CalibrationOutcome outcome, CycleOutput& out);
  void fail_reference(const std::string& why, CycleOutput& out);
  vision::RefineOptions refine_options() const;
  void process_frame(const FrameInput& f, double now_s, CycleOutput& out);
  void drain_calibration_frames(double now_s, bool final, CycleOutput& out);
  std::optional<SamplesAction> samples_csv() const;
  double led_epipolar_px(const LedObservation& leds) const;
  void feed_epipolar(double residual_px, CycleOutput& out);
  void feed_diameter(double ratio, CycleOutput& out);
  void feed_taper(double per_m, CycleOutput& out);
  void feed_scene(const vision::StereoConsistency& s, CycleOutput& out);
  void feed_marker(const vision::MarkerCheck& m, CycleOutput& out);
  bool degraded() const {
    return epipolar_.status().degraded || diameter_.status().drifted || taper_.status().drifted ||
           scene_.status().degraded ||
           marker_left_.status().drifted || marker_right_.status().drifted;
  }
  void publish(double now_s, bool new_frame, bool camera_configured, CycleOutput& out);
  void follow_pipe_size(const plc::BlockSnapshot& holding, const std::optional<double>& built_m, CycleOutput& out);
  bool size_pending() const;

  ServiceConfig cfg_;
  plc::Handshake handshake_;
  vision::EncoderHistory encoders_;
  vision::EncoderClock encoder_clock_;
  vision::GrabPointFilter filter_;
  vision::EpipolarMonitor epipolar_;
  vision::DriftMonitor diameter_;  // measured / configured pipe diameter
  vision::DriftMonitor taper_;     // the measured diameter's change along the pipe, per metre
  vision::EpipolarMonitor scene_;  // the scene check's median |epipolar distance|
  vision::DriftMonitor marker_left_, marker_right_;  // |found - predicted| of the gripper marker, px
  std::unique_ptr<vision::CalibrationSession> session_;
  // CALIB_REFERENCE: the step, its command while it runs, its solve job.
  std::unique_ptr<ReferenceStep> reference_;
  std::optional<std::uint16_t> reference_seq_;
  std::optional<std::uint64_t> reference_job_;
  std::uint64_t reference_jobs_ = 0;
  bool reference_fault_ = false;  // REFERENCE_REFUSED, latched
  bool reference_ran_ = false;    // a step has run since start (reference_pose_recorded valid)
  int reference_pose_ = 0;        // holding reference_pose this pass
  std::optional<vision::StereoModel> model_;
  Eigen::Matrix3d fundamental_ = Eigen::Matrix3d::Zero();
  vision::ImageSize image_size_;
  bool model_file_error_ = false;
  config::CameraSerials model_cameras_;  // the pair the active model was calibrated with
  config::ModelNotes model_notes_;       // the active model's choice and surveyed arm error
  config::CameraSerials seen_;           // the pair of the last frame (empty: unknown)
  bool pair_changed_ = false;            // seen_ is not model_cameras_: no results
  std::optional<config::CameraSerials> install_cameras_;  // the pair the install in flight records
  bool install_confirms_ = false;        // the install in flight is CONFIRM_CAMERAS
  std::optional<std::uint64_t> images_unpaired_, images_incomplete_;
  std::optional<std::string> internal_error_;
  std::optional<std::uint16_t> install_seq_;
  std::uint16_t done_seq_ = 0;
  struct PendingCalibFrame {
    double capture_time_s;
    LedObservation leds;
  };
  std::deque<PendingCalibFrame> pending_calib_;
  double gripper_height_m_ = 0.0;
  double last_now_s_ = -INFINITY;
  double last_frame_s_ = -INFINITY;  // box time of the last frame pair
  bool last_left_ok_ = false, last_right_ok_ = false;
  bool overrun_ = false;  // the last frame took longer than health.processing_budget_s
  FrameValues last_;      // the last frame's values
  double pipe_diameter_m_ = 0.0;        // the locator in use looks for this diameter
  double requested_diameter_m_ = 0.0;   // the PLC's pipe_diameter, else detect.pipe.diameter_m
  std::optional<double> locator_in_flight_m_;  // a locator for this diameter is being built
};

}  // namespace tdh::service
