// The service's cycle driven with numbers: every status bit and fault code
// set and cleared, the command handshake, the calibration phases, the
// filter's lead and the fault ranking. The register image is the real one
// (the PLC's writes go through write_holding_values, the cycle's output is
// written with write_registers and read back by name).
#include "tdh/service/cycle.hpp"

#include "tdh/config/yaml_reader.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/sim/world.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace tdh::service {
namespace {

namespace n = plc::names;
using plc::FaultCode;

vision::StereoModel true_model() {
  const sim::World w = sim::default_world();
  vision::StereoModel m;
  m.method = vision::ModelMethod::refined;
  m.image = {640, 480};
  m.left = w.rig.left;
  m.right = w.rig.right;
  m.figures.holdout_samples = 400;
  m.figures.mae_ed_m = 0.002;
  m.figures.max_ed_m = 0.006;
  return m;
}

ServiceConfig test_config(const std::string& extra = "") {
  return parse_service_config(config::YamlReader::load_string(
      "plc_contract: {register_map: " + std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml}\n" + extra,
      "vision.yaml"));
}

// The PLC, the encoders and the camera around one cycle, on a clock the test owns.
struct Bench {
  explicit Bench(bool with_model = true, const std::string& extra = "", bool model_file_error = false,
                 config::CameraSerials model_cameras = {})
      : cfg(test_config(extra)),
        map(plc::load_register_map(cfg.contract.register_map_path)),
        image(map),
        cycle(cfg, cfg.contract.handshake, 16, with_model ? std::optional(true_model()) : std::nullopt,
              model_file_error, std::move(model_cameras)) {}
  // With this model and its file's notes (the choice, the surveyed arm error).
  Bench(const vision::StereoModel& model, config::ModelNotes notes, const std::string& extra = "")
      : cfg(test_config(extra)),
        map(plc::load_register_map(cfg.contract.register_map_path)),
        image(map),
        cycle(cfg, cfg.contract.handshake, 16, model, false, {}, std::move(notes)) {}

  ServiceConfig cfg;
  std::shared_ptr<const plc::RegisterMap> map;
  plc::RegisterImage image;
  Cycle cycle;
  double t = 1000.0;
  std::uint16_t heartbeat = 0, seq = 0;
  bool plc_alive = true, encoders_alive = true;
  CycleOutput out;

  void write(std::string_view name, double v) { ASSERT_TRUE(image.write_holding_value(name, v, 0).ok()) << name; }
  void command(plc::Command c, double param = 0) {
    write(n::command, static_cast<double>(c));
    write(n::command_param, param);
    write(n::command_seq, ++seq);
  }
  // One pass `dt` later; `frame`: a pair captured 20 ms before.
  CycleResult step(double dt, std::optional<FrameInput> frame = std::nullopt, CycleInput in = {}) {
    t += dt;
    if (plc_alive) write(n::plc_heartbeat, ++heartbeat);
    if (encoders_alive) {
      EncoderReading r;
      r.rx_time_s = t;
      // The PLC's sample counter counts its 10 ms scans, written or not.
      r.counter = static_cast<std::uint16_t>(std::lround((t - 1000.0) / 0.01));
      r.joints = {0.0, 0.8, -1.5707963};
      cycle.add_encoders({r});
    }
    in.now_s = t;
    in.holding = image.holding();
    if (frame && std::isnan(frame->capture_time_s)) frame->capture_time_s = t - 0.02;
    in.frame = std::move(frame);
    const CycleResult res = cycle.update(in, out);
    if (res == CycleResult::ok) image.update_input([&](plc::InputUpdate& u) { write_registers(out, u); });
    return res;
  }
  // A pipe seen with its grab point at (x, y), in a pair captured 20 ms
  // before the pass it is given to.
  FrameInput pipe(double x = 0.0, double y = 1.75, double processing_s = 0.01) const {
    FrameInput f;
    f.capture_time_s = NAN;
    f.image = {640, 480};
    PipeObservation p;
    p.found = true;
    p.grab_point_m = {x, y, 0.0};
    p.axis_dir = vision::Vec3::UnitZ();
    p.stereo_points = 150;
    p.quality = 0.9;
    p.fit_rms_m = 0.001;
    p.diameter_m = 0.073;
    f.pipe = p;
    f.processing_s = processing_s;
    return f;
  }
  // Runs the cycle for `seconds` at 30 Hz with a pipe in view.
  void track(double seconds, double x = 0.0) {
    for (double s = 0.0; s < seconds; s += 1.0 / 30.0) step(1.0 / 30.0, pipe(x));
  }
  bool bit(std::string_view b) const { return image.input()->bit(n::status, b); }
  double value(std::string_view name) const { return image.input()->get(name).value; }
  bool valid(std::string_view name) const { return image.input()->get(name).valid(); }
  FaultCode fault() const { return static_cast<FaultCode>(image.input()->get(n::fault_code).code); }
  plc::CommandState cmd_state() const { return static_cast<plc::CommandState>(image.input()->get(n::cmd_state).code); }
  plc::CommandError cmd_error() const { return static_cast<plc::CommandError>(image.input()->get(n::cmd_error).code); }
  plc::CalibPhase phase() const { return static_cast<plc::CalibPhase>(image.input()->get(n::calib_phase).code); }
};

TEST(Cycle, StartsWithCamerasNotOkUntilTheFirstPair) {
  Bench b;
  b.step(0.01);
  EXPECT_TRUE(b.bit(n::bit_online));
  EXPECT_FALSE(b.bit(n::bit_camera_left_ok));
  EXPECT_FALSE(b.bit(n::bit_camera_right_ok));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));
  EXPECT_TRUE(b.bit(n::bit_calibrated));
  EXPECT_TRUE(b.bit(n::bit_fault));
  EXPECT_EQ(b.fault(), FaultCode::cameras_lost);
}

TEST(Cycle, ATrackedPipeGivesValidSetPointsInReach) {
  Bench b;
  b.track(0.5);
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_FALSE(b.bit(n::bit_fault));
  EXPECT_TRUE(b.bit(n::bit_camera_left_ok));
  EXPECT_TRUE(b.bit(n::bit_camera_right_ok));
  EXPECT_TRUE(b.bit(n::bit_plc_link_ok));
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  EXPECT_TRUE(b.bit(n::bit_target_in_reach));
  EXPECT_NEAR(b.value(n::grab_x), 0.0, 1e-3);
  EXPECT_NEAR(b.value(n::grab_y), 1.75, 1e-3);
  EXPECT_TRUE(b.valid(n::setpoint_d2));
  EXPECT_EQ(b.value(n::stereo_points), 150);
  EXPECT_NEAR(b.value(n::processing_latency), 0.01, 1e-4);
}

// Which model is active, for the PLC: the camera model, the arm model and
// its uncertainty (from the model and its file's notes), the reference
// points' accuracy with a surveyed arm error; invalid codes where there is
// nothing to say.
TEST(Cycle, PublishesWhichCameraAndArmModelIsActive) {
  {
    Bench b(false);
    b.step(0.01);
    EXPECT_EQ(b.value(n::camera_model), 0.0);
    EXPECT_EQ(b.value(n::arm_model), 0.0);
    EXPECT_FALSE(b.valid(n::arm_model_uncertainty));
    EXPECT_FALSE(b.valid(n::reference_accuracy));
    EXPECT_FALSE(b.valid(n::reference_pose_recorded));
  }
  {
    vision::StereoModel m = true_model();
    m.arm_sag = vision::ArmSag{1.25, 0.0125};
    config::ModelNotes notes;
    notes.choice = "refined_arm";
    notes.choice_reason = "refined_arm: held-out error 2.36 mm over 6 blocks of the sweep";
    notes.arm_uncertainty_m = 0.0006;
    Bench b(m, notes);
    b.step(0.01);
    EXPECT_EQ(b.value(n::camera_model), 3.0);  // REFINED
    EXPECT_EQ(b.value(n::arm_model), 1.0);     // IN_SITU_SAG
    EXPECT_NEAR(b.value(n::arm_model_uncertainty), 0.0006, 1e-9);
    EXPECT_FALSE(b.valid(n::reference_accuracy));
    EXPECT_EQ(b.cycle.model_notes().choice, "refined_arm");
  }
  {
    vision::StereoModel m = true_model();
    m.method = vision::ModelMethod::sdlt;  // the registers name it; the values are the true rig's
    Bench b(m, config::ModelNotes{});
    b.step(0.01);
    EXPECT_EQ(b.value(n::camera_model), 2.0);  // SDLT
    EXPECT_EQ(b.value(n::arm_model), 0.0);     // NONE: no uncertainty to give
    EXPECT_FALSE(b.valid(n::arm_model_uncertainty));
  }
}

// With a surveyed arm error in the active model file, the published
// set-points put the REAL gripper (forward kinematics plus the fitted error)
// on the grab point; forward kinematics alone would put it on the grab point
// and the real gripper 7.2 mm off. The error here: 6 mm sideways and 4 mm
// back in the torso's frame, plus 5 mm sideways per metre of d2 from its
// middle (thesis 6.2.2's polynomial in the joints).
TEST(Cycle, SetpointsCompensateTheSurveyedArmError) {
  vision::ArmPolynomial p;
  p.order = 1;
  p.d2_mid_m = 1.0;
  p.d2_half_m = 0.4;
  p.lateral_mid_m = 0.0;
  p.lateral_half_m = 0.5;
  p.coeffs = {vision::Vec3(0.006, -0.004, -0.01), vision::Vec3(0.002, 0.0, 0.0), vision::Vec3::Zero()};
  config::ModelNotes notes;
  notes.choice = "refined+reference";
  notes.arm_poly = p;
  notes.arm_uncertainty_m = 0.0008;
  for (double x : {0.0, 0.25, -0.3}) {
    Bench b(true_model(), notes);
    b.track(0.5, x);
    ASSERT_TRUE(b.bit(n::bit_target_in_reach));
    const vision::Vec2 grab(b.value(n::grab_x), b.value(n::grab_y));
    const vision::Joints q{b.value(n::setpoint_theta1), b.value(n::setpoint_d2), b.value(n::setpoint_theta3)};
    const auto& g = b.cfg.robot.geometry;
    const vision::Vec3 fk = vision::forward(g, q);
    const vision::Vec3 real = fk + p.error_m(q.theta1_rad, q.d2_m, g.a3_m * std::cos(q.theta3_rad), 0.0);
    // Within the registers' resolution (0.1 mm of the grab point; 1 urad and 10 um of the joints).
    EXPECT_LT((real.head<2>() - grab).norm(), 0.0004) << "x " << x;
    EXPECT_GT((fk.head<2>() - grab).norm(), 0.006) << "x " << x;
    EXPECT_EQ(b.value(n::arm_model), 2.0);  // SURVEYED
    EXPECT_NEAR(b.value(n::arm_model_uncertainty), 0.0008, 1e-9);
  }
}

TEST(Cycle, ALostCameraClearsResultsAndTargetInReachWithinItsTimeout) {
  Bench b;
  b.track(0.5);
  ASSERT_TRUE(b.bit(n::bit_target_in_reach));
  b.step(0.05);  // 50 ms without a pair: still within camera_timeout_s (80 ms)
  EXPECT_TRUE(b.bit(n::bit_camera_left_ok));
  b.step(0.04);  // 90 ms
  EXPECT_FALSE(b.bit(n::bit_camera_left_ok));
  EXPECT_FALSE(b.bit(n::bit_camera_right_ok));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));  // never left set with results_valid clear
  EXPECT_EQ(b.fault(), FaultCode::cameras_lost);
  b.track(0.1);
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, OneFailedCameraNamesTheCamera) {
  Bench b;
  b.track(0.3);
  FrameInput f = b.pipe();
  f.left_ok = false;
  b.step(1.0 / 30.0, f);
  EXPECT_FALSE(b.bit(n::bit_camera_left_ok));
  EXPECT_TRUE(b.bit(n::bit_camera_right_ok));
  EXPECT_EQ(b.fault(), FaultCode::camera_left_lost);
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));
  f = b.pipe();
  f.right_ok = false;
  b.step(1.0 / 30.0, f);
  EXPECT_TRUE(b.bit(n::bit_camera_left_ok));
  EXPECT_FALSE(b.bit(n::bit_camera_right_ok));
  EXPECT_EQ(b.fault(), FaultCode::camera_right_lost);
  b.track(0.1);
  EXPECT_EQ(b.fault(), FaultCode::none);
}

TEST(Cycle, PlcHeartbeatTimeoutIsPlcLinkLost) {
  Bench b;
  b.track(0.5);
  b.plc_alive = false;
  b.track(0.9);  // plc_heartbeat_timeout_s 1.0 after the last change
  EXPECT_TRUE(b.bit(n::bit_plc_link_ok));
  b.track(0.2);
  EXPECT_FALSE(b.bit(n::bit_plc_link_ok));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));
  EXPECT_EQ(b.fault(), FaultCode::plc_link_lost);
  b.plc_alive = true;
  b.track(0.1);
  EXPECT_EQ(b.fault(), FaultCode::none);
}

TEST(Cycle, StaleEncodersAreEncoderStale) {
  Bench b;
  b.track(0.5);
  b.encoders_alive = false;
  b.track(0.2);  // newest sample stamped 14 ms before its arrival: 0.214 s old
  EXPECT_EQ(b.fault(), FaultCode::none);
  b.track(0.1);
  EXPECT_EQ(b.fault(), FaultCode::encoder_stale);
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  b.encoders_alive = true;
  b.track(0.2);
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, AnOverrunFrameIsNotValidAndSetsProcessingOverrun) {
  Bench b;
  b.track(0.5);
  b.step(1.0 / 30.0, b.pipe(0.0, 1.75, 0.15));  // over the 0.1 s budget
  EXPECT_EQ(b.fault(), FaultCode::processing_overrun);
  EXPECT_TRUE(b.bit(n::bit_fault));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));
  b.step(1.0 / 30.0, b.pipe(0.0, 1.75, 0.02));  // within: cleared by the next frame
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, AnInternalErrorIsLatchedUntilResetFaults) {
  Bench b;
  b.track(0.5);
  CycleInput in;
  in.internal_error = "detector: cv::Exception";
  b.step(1.0 / 30.0, b.pipe(), in);
  EXPECT_EQ(b.fault(), FaultCode::internal_error);
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  b.track(1.0);
  EXPECT_EQ(b.fault(), FaultCode::internal_error);
  b.command(plc::Command::reset_faults);
  b.track(0.1);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, NoModelIsNoCalibrationWithoutTheFaultBit) {
  Bench b(false);
  b.track(0.5);
  EXPECT_EQ(b.fault(), FaultCode::no_calibration);
  EXPECT_FALSE(b.bit(n::bit_fault));
  EXPECT_FALSE(b.bit(n::bit_calibrated));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.valid(n::grab_x));
}

TEST(Cycle, AnUnreadableModelFileIsLatchedUntilResetFaults) {
  Bench b(false, "", true);
  b.track(0.3);
  EXPECT_EQ(b.fault(), FaultCode::model_file_error);
  EXPECT_TRUE(b.bit(n::bit_fault));
  b.command(plc::Command::reset_faults);
  b.track(0.1);
  EXPECT_EQ(b.fault(), FaultCode::no_calibration);
}

TEST(Cycle, FaultsAreRankedCamerasFirst) {
  Bench b(false, "", true);  // model file error and no calibration
  b.plc_alive = false;
  b.encoders_alive = false;
  b.step(2.0);
  EXPECT_EQ(b.fault(), FaultCode::cameras_lost);
  b.step(0.02, b.pipe());
  EXPECT_EQ(b.fault(), FaultCode::model_file_error);
  b.command(plc::Command::reset_faults);  // not taken: the PLC link is down
  b.step(0.02, b.pipe());
  EXPECT_EQ(b.fault(), FaultCode::model_file_error);
  b.plc_alive = true;
  b.step(0.02, b.pipe());
  b.step(0.02, b.pipe());  // the link is up; a new sequence is now taken
  b.command(plc::Command::reset_faults);
  b.step(0.02, b.pipe());
  EXPECT_EQ(b.fault(), FaultCode::encoder_stale);
  b.encoders_alive = true;
  b.step(0.02, b.pipe());
  EXPECT_EQ(b.fault(), FaultCode::no_calibration);
}

TEST(Cycle, TheFilterPredictsToPublishTimePlusLead) {
  Bench b;
  // A pipe moving at 0.1 m/s in x: the published grab point leads the
  // measurement (captured 20 ms before the pass) by 20 ms + lead_s (40 ms).
  double x = 0.0;
  for (int i = 0; i < 90; ++i) {
    x = 0.1 * (b.t + 1.0 / 30.0 - 0.02 - 1000.0);
    b.step(1.0 / 30.0, b.pipe(x));
  }
  EXPECT_NEAR(b.value(n::grab_x), x + 0.1 * (0.02 + 0.04), 0.0015);
}

TEST(Cycle, CommandsThatDoNotApplyAreRefused) {
  Bench b;
  b.track(0.3);
  b.command(plc::Command::calib_accept);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::not_allowed_now);
  b.command(plc::Command::calib_done);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);
  b.command(static_cast<plc::Command>(6));  // RESET_FAULTS: always completes
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_EQ(b.value(n::cmd_ack_seq), b.seq);
}

// LED frames for the calibration: four LEDs matched in both images.
FrameInput led_frame(double capture_s, int i) {
  FrameInput f;
  f.capture_time_s = capture_s;
  f.image = {640, 480};
  LedObservation l;
  l.ok = true;
  for (int k = 0; k < 4; ++k) {
    l.left_px.push_back({300.0 + i, 100.0 + 80.0 * k});
    l.right_px.push_back({120.0 + i, 100.0 + 80.0 * k});
  }
  f.leds = l;
  return f;
}

// CALIB_REFERENCE through the cycle: refused without a survey and without a
// calibration since start; with both, the pose the PLC announces is
// recorded (reference_pose_recorded), and a survey of one pose is refused by
// the fit (too few poses): the command fails, fault 13, the proposal it
// started from still awaits its decision.
TEST(Cycle, CalibReferenceRecordsTheAnnouncedPoseAndRefusesTooFewPoses) {
  Bench b;
  b.track(0.3);
  b.command(plc::Command::calib_reference);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);  // no survey configured
  EXPECT_EQ(b.cmd_error(), plc::CommandError::not_allowed_now);
  std::vector<vision::ReferencePoint> survey;
  for (int k = 0; k < 4; ++k) {
    vision::ReferencePoint p;
    p.joints = {0.0, 0.8, -1.5707963};  // where the bench's encoders stand
    p.led_height_m = 0.085 + 0.1 * k;
    p.surveyed_p0 = vision::Vec3(0.0, 1.8, p.led_height_m);
    p.line = 2 + k;
    survey.push_back(p);
  }
  b.cycle.set_survey(group_survey(survey));
  b.command(plc::Command::calib_reference);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);  // no calibration since start
  EXPECT_EQ(b.cmd_error(), plc::CommandError::not_allowed_now);

  b.command(plc::Command::calib_start, 80);
  b.step(0.01);
  for (int i = 0; i < 30; ++i) b.step(1.0 / 30.0, led_frame(b.t + 1.0 / 30.0 - 0.05, i));
  b.step(0.1);
  b.command(plc::Command::calib_done);
  b.step(0.01);
  ASSERT_TRUE(b.out.solve.has_value());
  vision::CalibrationOutcome o;
  o.model = true_model();
  o.refined = o.model->figures;
  CycleInput done;
  done.solve = std::make_pair(b.out.solve->id, o);
  b.step(0.01, std::nullopt, done);
  ASSERT_EQ(b.phase(), plc::CalibPhase::awaiting_decision);

  b.command(plc::Command::calib_reference, 2);  // more poses than the survey has
  b.step(0.01);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::parameter_out_of_range);
  b.command(plc::Command::calib_reference);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::executing);
  EXPECT_EQ(b.phase(), plc::CalibPhase::collecting);
  EXPECT_TRUE(b.bit(n::bit_calibrating));
  EXPECT_EQ(b.cycle.task_for(b.t, *b.image.holding()).kind, DetectKind::leds);
  EXPECT_EQ(b.value(n::reference_pose_recorded), 0);
  // Moving: frames are not the pose's.
  for (int i = 0; i < 10; ++i) b.step(1.0 / 30.0, led_frame(b.t + 1.0 / 30.0 - 0.05, 0));
  EXPECT_EQ(b.value(n::reference_pose_recorded), 0);
  b.write(n::reference_pose, 1);
  for (int i = 0; i < 10 && b.value(n::reference_pose_recorded) == 0; ++i)
    b.step(1.0 / 30.0, led_frame(b.t + 1.0 / 30.0 - 0.05, 0));
  EXPECT_EQ(b.value(n::reference_pose_recorded), 1);
  // One pose cannot constrain the polynomial: refused, fault 13.
  EXPECT_EQ(b.cmd_state(), plc::CommandState::failed);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::execution_failed);
  EXPECT_EQ(b.fault(), FaultCode::reference_refused);
  EXPECT_TRUE(b.bit(n::bit_fault));
  EXPECT_FALSE(b.bit(n::bit_calibrating));
  EXPECT_EQ(b.phase(), plc::CalibPhase::awaiting_decision);  // the proposal still waits
  bool logged = false;
  for (const auto& e : b.out.log) logged = logged || e.text.find("reference refused") != std::string::npos;
  EXPECT_TRUE(logged);
  b.command(plc::Command::reset_faults);
  b.step(0.01);
  EXPECT_EQ(b.fault(), FaultCode::none);
  b.command(plc::Command::calib_accept);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::executing);  // the in-situ model is installed
}

TEST(Cycle, CalibrationPhasesFromStartToAccept) {
  Bench b;
  b.track(0.3);
  b.command(plc::Command::calib_start, 80);  // 80 samples: 20 frames of 4 LEDs
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_EQ(b.phase(), plc::CalibPhase::collecting);
  EXPECT_TRUE(b.bit(n::bit_calibrating));
  EXPECT_FALSE(b.bit(n::bit_results_valid));  // no results while calibrating
  EXPECT_EQ(b.cycle.task_for(b.t, *b.image.holding()).kind, DetectKind::leds);
  // A second START while collecting is busy.
  b.command(plc::Command::calib_start);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::busy);
  for (int i = 0; i < 30; ++i) b.step(1.0 / 30.0, led_frame(b.t + 1.0 / 30.0 - 0.05, i));
  b.step(0.1);  // the last frames' encoder samples arrive
  EXPECT_EQ(b.value(n::calib_samples), 120);
  EXPECT_EQ(b.value(n::calib_progress), 100);
  b.command(plc::Command::calib_done);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::executing);
  EXPECT_EQ(b.phase(), plc::CalibPhase::solving);
  ASSERT_TRUE(b.out.solve.has_value());
  ASSERT_TRUE(b.out.save_samples.has_value());
  EXPECT_EQ(b.out.save_samples->samples, 120u);
  // The runner's worker finishes the solve: a model that passed the accuracy test.
  vision::CalibrationOutcome o;
  o.model = true_model();
  o.refined = o.model->figures;
  CycleInput done;
  done.solve = std::make_pair(b.out.solve->id, o);
  b.step(0.01, std::nullopt, done);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_EQ(b.phase(), plc::CalibPhase::awaiting_decision);
  EXPECT_TRUE(b.bit(n::bit_calibration_done));
  EXPECT_FALSE(b.bit(n::bit_calibrating));
  EXPECT_EQ(b.value(n::accuracy_points), 400);
  EXPECT_NEAR(b.value(n::accuracy_mae), 0.002, 1e-4);
  b.command(plc::Command::calib_accept);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::executing);  // the install is running
  ASSERT_TRUE(b.out.install.has_value());
  EXPECT_EQ(b.cycle.install_in_flight(), b.seq);
  CycleInput installed;
  installed.install_error = "";
  b.step(0.01, std::nullopt, installed);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_EQ(b.phase(), plc::CalibPhase::accepted);
  ASSERT_TRUE(b.out.activated.has_value());
  EXPECT_TRUE(b.bit(n::bit_calibrated));
}

TEST(Cycle, AFailedInstallFailsAcceptAndKeepsTheOldModel) {
  Bench b(false);
  b.track(0.3);
  b.command(plc::Command::calib_start, 80);
  b.step(0.01);
  for (int i = 0; i < 30; ++i) b.step(1.0 / 30.0, led_frame(b.t + 1.0 / 30.0 - 0.05, i));
  b.step(0.1);
  b.command(plc::Command::calib_done);
  b.step(0.01);
  ASSERT_TRUE(b.out.solve.has_value());
  vision::CalibrationOutcome o;
  o.model = true_model();
  o.refined = o.model->figures;
  CycleInput done;
  done.solve = std::make_pair(b.out.solve->id, o);
  b.step(0.01, std::nullopt, done);
  b.command(plc::Command::calib_accept);
  b.step(0.01);
  CycleInput installed;
  installed.install_error = "model.yaml: No space left on device";
  b.step(0.01, b.pipe(), installed);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::failed);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::execution_failed);
  EXPECT_EQ(b.fault(), FaultCode::model_file_error);
  EXPECT_FALSE(b.bit(n::bit_calibrated));
  EXPECT_EQ(b.phase(), plc::CalibPhase::awaiting_decision);  // still decidable: REJECT or ACCEPT again
}

TEST(Cycle, CalibrationFailsWithTooFewFramesAndCanBeAborted) {
  Bench b;
  b.track(0.3);
  b.command(plc::Command::calib_start, 80);
  b.step(0.01);
  for (int i = 0; i < 3; ++i) b.step(1.0 / 30.0, led_frame(b.t + 1.0 / 30.0 - 0.05, i));
  b.command(plc::Command::calib_done);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::failed);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::execution_failed);
  EXPECT_EQ(b.phase(), plc::CalibPhase::failed);
  EXPECT_TRUE(b.bit(n::bit_calibration_failed));
  b.step(0.01, b.pipe());
  EXPECT_EQ(b.fault(), FaultCode::calibration_failed);
  b.command(plc::Command::calib_start, 80);
  b.step(0.01);
  b.command(plc::Command::calib_abort);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_EQ(b.phase(), plc::CalibPhase::aborted);
  EXPECT_FALSE(b.bit(n::bit_calibrating));
  b.track(0.2);
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));  // the old model is still in use
}

TEST(Cycle, ADegradedModelStopsResultsOnlyWithPolicyStop) {
  for (const bool stop : {false, true}) {
    Bench b(true, stop ? "health: {on_degraded: stop}\n" : "health: {on_degraded: warn}\n");
    for (int i = 0; i < 60; ++i) {
      FrameInput f = b.pipe();
      f.pipe->epipolar_residual_px = 4.0;  // above degrade_px 2.0 for more than min_frames
      b.step(1.0 / 30.0, f);
    }
    EXPECT_TRUE(b.bit(n::bit_model_degraded));
    EXPECT_EQ(b.fault(), FaultCode::model_degraded);
    EXPECT_TRUE(b.bit(n::bit_fault));
    EXPECT_EQ(b.bit(n::bit_results_valid), !stop);
    EXPECT_EQ(b.bit(n::bit_target_in_reach), !stop);
  }
}

// A camera panned in its mount changes the depth, so the pipe's measured
// diameter: a steady bias beyond health.diameter.degrade (4 %) flags the model
// with half the window (20 frames: at 10 the median is (0.94 + 0.97) / 2,
// 4.5 % off; 0.33 s at 30 Hz).
TEST(Cycle, ThePipesDiameterDriftingDegradesTheModel) {
  Bench b(true, "health: {on_degraded: stop}\n");
  for (int i = 0; i < 60; ++i) {
    FrameInput f = b.pipe();
    f.pipe->diameter_m = 0.073 * (i % 2 ? 1.03 : 0.97);  // noise, no bias
    b.step(1.0 / 30.0, f);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  int frames = 0;
  while (!b.bit(n::bit_model_degraded) && frames < 100) {
    FrameInput f = b.pipe();
    f.pipe->diameter_m = 0.073 * 0.94;
    b.step(1.0 / 30.0, f);
    ++frames;
  }
  EXPECT_EQ(frames, 10);
  EXPECT_EQ(b.fault(), FaultCode::model_degraded);
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));
  EXPECT_NEAR(b.cycle.diameter().median, 0.955, 1e-9);
}

// A camera rolled in its mount tilts the fitted depth along the pipe, so its
// measured diameter tapers (about roll / baseline: 2.4 % per metre for 1 deg
// at 0.53 m on the renders). health.taper: window 20, degrade 1 % per metre:
// the even window's median passes it with 10 tapered pipes (0.33 s at 30 Hz).
TEST(Cycle, AnUntaperedPipeIsHealthyAndATaperedOneDegradesTheModel) {
  Bench b(true, "health: {on_degraded: stop}\n");
  for (int i = 0; i < 60; ++i) {
    FrameInput f = b.pipe();
    f.pipe->taper_per_m = i % 2 ? 0.004 : -0.004;  // noise, no bias
    b.step(1.0 / 30.0, f);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_EQ(b.cycle.taper().samples, 20u);
  EXPECT_EQ(b.image.input()->get(n::degraded_cues).code, 0u);
  EXPECT_NEAR(b.value(n::pipe_taper), 0.0, 1e-9);  // the even window's middle pair: -0.004 and 0.004
  // A pipe seen too short for a taper (NaN) is no vote.
  for (int i = 0; i < 30; ++i) b.step(1.0 / 30.0, b.pipe());
  EXPECT_EQ(b.cycle.taper().samples, 20u);
  int frames = 0;
  std::string journal;
  while (!b.bit(n::bit_model_degraded) && frames < 100) {
    FrameInput f = b.pipe();
    f.pipe->taper_per_m = -0.024;
    b.step(1.0 / 30.0, f);
    for (const LogEvent& e : b.out.log)
      if (e.text.find("model degraded") != std::string::npos) journal = e.text;
    ++frames;
  }
  EXPECT_EQ(frames, 10);
  EXPECT_EQ(b.fault(), FaultCode::model_degraded);
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_NE(journal.find("changes by -1.40 % per metre along it (median of 20 pipes): a camera rolled"),
            std::string::npos)
      << journal;
  // The PLC sees which cue and its figure (input registers 45, 49).
  EXPECT_TRUE(b.image.input()->bit(n::degraded_cues, n::bit_cue_pipe_taper));
  EXPECT_FALSE(b.image.input()->bit(n::degraded_cues, n::bit_cue_marker_right));
  EXPECT_NEAR(b.value(n::pipe_taper), -0.014, 1e-4);
  for (int i = 0; i < 20; ++i) {
    FrameInput f = b.pipe();
    f.pipe->taper_per_m = 0.001;
    b.step(1.0 / 30.0, f);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_EQ(b.fault(), FaultCode::none);
}

TEST(Cycle, TheTaperSectionRejectsUnknownKeysAndAnInvertedHysteresis) {
  auto error = [](const std::string& yaml) {
    try {
      test_config(yaml);
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("health: {taper: {degrade: 0.01}}\n").find("health.taper.degrade"), std::string::npos);
  EXPECT_NE(error("health: {taper: {degrade_per_m: 0.01, recover_per_m: 0.02}}\n").find("health.taper.recover_per_m"),
            std::string::npos);
  EXPECT_NE(error("health: {taper: {window_frames: 5, min_frames: 10}}\n").find("health.taper.min_frames"),
            std::string::npos);
  const ServiceConfig c = test_config("health: {taper: {degrade_per_m: 0.02, recover_per_m: 0.01}}\n");
  EXPECT_EQ(c.health.taper.degrade, 0.02);
  EXPECT_EQ(c.health.taper.window, 20u);
}

// The scene check's verdicts (a tilted camera moves the scene's corners off
// their epipolar lines): 4 verdicts above 2 px in a window of 8 flag the
// model; checks without a verdict (a textureless scene) are no votes.
TEST(Cycle, SceneChecksOffTheirEpipolarLinesDegradeTheModel) {
  Bench b;
  vision::StereoConsistency none;
  none.status = vision::ConsistencyStatus::few_corners;
  none.reason = "too few textured points";
  for (int i = 0; i < 20; ++i) {
    CycleInput in;
    in.scene = none;
    b.step(1.0 / 30.0, b.pipe(), in);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_EQ(b.cycle.scene().total, 0u);
  vision::StereoConsistency ok;
  ok.status = vision::ConsistencyStatus::ok;
  ok.median_abs_px = 0.6;
  for (int i = 0; i < 8; ++i) {
    CycleInput in;
    in.scene = ok;
    b.step(1.0 / 30.0, b.pipe(), in);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  vision::StereoConsistency tilted = ok;
  tilted.median_abs_px = 4.6;  // the right camera tilted 0.3 deg at f = 875 px
  int checks = 0;
  while (!b.bit(n::bit_model_degraded) && checks < 20) {
    CycleInput in;
    in.scene = tilted;
    b.step(1.0 / 30.0, b.pipe(), in);
    ++checks;
  }
  EXPECT_EQ(checks, 4);  // the epipolar monitor takes the upper middle of an even window: 4 of 8
  EXPECT_EQ(b.fault(), FaultCode::model_degraded);
}

// The gripper marker found off its prediction in one camera: that camera
// turned in its mount (about f * angle: 4.6 px per 0.3 deg at f = 875).
// health.marker: window 10, at least 6 frames, degrade 3 px, recover 2 px.
vision::MarkerCheck marker_seen(const vision::Vec2& left_off, const vision::Vec2& right_off) {
  vision::MarkerCheck m;
  m.status = vision::MarkerStatus::ok;
  m.left.status = m.right.status = vision::MarkerStatus::ok;
  m.left.offset_px = left_off;
  m.right.offset_px = right_off;
  m.epipolar_px = std::abs(left_off.y() - right_off.y());
  return m;
}

TEST(Cycle, TheGripperMarkerIsAskedForWhenPredictedInView) {
  Bench b;
  for (int i = 0; i < 5; ++i) b.step(0.01);
  FrameTask t = b.cycle.task_for(b.t - 0.005, *b.image.holding());
  EXPECT_EQ(t.kind, DetectKind::pipe);
  EXPECT_TRUE(t.marker);  // the gripper at y0 = 1.8 m, straight ahead: in both images
  Bench off(true, "health: {marker: {enabled: false}}\n");
  for (int i = 0; i < 5; ++i) off.step(0.01);
  EXPECT_FALSE(off.cycle.task_for(off.t - 0.005, *off.image.holding()).marker);
  // A metre back towards the torso: below the images.
  Bench far(true, "health: {marker: {offset_m: [-1.0, 0.0, 0.1]}}\n");
  for (int i = 0; i < 5; ++i) far.step(0.01);
  EXPECT_FALSE(far.cycle.task_for(far.t - 0.005, *far.image.holding()).marker);
}

TEST(Cycle, TheGripperMarkerOffInOneCameraDegradesTheModelAndNamesTheCamera) {
  Bench b(true, "health: {on_degraded: stop}\n");
  for (int i = 0; i < 60; ++i) {
    FrameInput f = b.pipe();
    const double e = i % 2 ? 0.6 : -0.6;  // detection noise, no bias
    f.marker = marker_seen({e, -e}, {-e, e});
    b.step(1.0 / 30.0, f);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  // Frames the marker is not measured in (hidden, not visible) feed nothing.
  for (int i = 0; i < 30; ++i) {
    FrameInput f = b.pipe();
    f.marker = vision::MarkerCheck{};
    f.marker->status = vision::MarkerStatus::behind_pipe;
    f.marker->why = "behind the pipe in the left image";
    b.step(1.0 / 30.0, f);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_EQ(b.cycle.marker(vision::CameraSide::left).samples, 10u);
  int frames = 0;
  std::string journal;
  while (!b.bit(n::bit_model_degraded) && frames < 100) {
    FrameInput f = b.pipe();
    f.marker = marker_seen({0.2, -0.1}, {0.4, 6.1});  // the right camera tilted by 0.4 deg
    b.step(1.0 / 30.0, f);
    for (const LogEvent& e : b.out.log)
      if (e.text.find("model degraded") != std::string::npos) journal = e.text;
    ++frames;
  }
  // Half the window and one: the median of the even window is the mean of
  // its two middle values, (0.x + 6.1) / 2 > 3 px at the fifth frame (0.17 s at 30 Hz).
  EXPECT_EQ(frames, 5);
  EXPECT_EQ(b.fault(), FaultCode::model_degraded);
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.cycle.marker(vision::CameraSide::left).drifted);
  EXPECT_TRUE(b.cycle.marker(vision::CameraSide::right).drifted);
  EXPECT_NEAR(b.cycle.marker(vision::CameraSide::right).median, 0.5 * (std::hypot(0.6, 0.6) + std::hypot(0.4, 6.1)),
              1e-9);
  EXPECT_NE(journal.find("px off in the right camera (median of 10; this frame +0.4, +6.1 px"), std::string::npos)
      << journal;
  EXPECT_TRUE(b.image.input()->bit(n::degraded_cues, n::bit_cue_marker_right));
  EXPECT_FALSE(b.image.input()->bit(n::degraded_cues, n::bit_cue_marker_left));
  EXPECT_NEAR(b.value(n::marker_offset_right), 0.5 * (std::hypot(0.6, 0.6) + std::hypot(0.4, 6.1)), 0.05);
  EXPECT_NEAR(b.value(n::marker_offset_left), 0.5 * (std::hypot(0.6, 0.6) + std::hypot(0.2, 0.1)), 0.05);
  // Put back (or recalibrated): healthy again below recover_px.
  for (int i = 0; i < 10; ++i) {
    FrameInput f = b.pipe();
    f.marker = marker_seen({0.2, -0.1}, {0.3, 0.5});
    b.step(1.0 / 30.0, f);
  }
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
  EXPECT_EQ(b.fault(), FaultCode::none);
}

TEST(Cycle, TheGripperMarkerSectionRejectsUnknownKeysAndBadValues) {
  auto error = [](const std::string& yaml) {
    try {
      test_config(yaml);
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error("health: {marker: {radius_px: 20}}\n").find("health.marker.radius_px"), std::string::npos);
  EXPECT_NE(error("health: {marker: {degrade_px: 2, recover_px: 3}}\n").find("health.marker.recover_px"),
            std::string::npos);
  EXPECT_NE(error("health: {marker: {offset_m: [0, 0.1]}}\n").find("health.marker.offset_m"), std::string::npos);
  const ServiceConfig c = test_config("health: {marker: {search_radius_px: 30, offset_m: [0.05, -0.1, 0.2]}}\n");
  EXPECT_EQ(c.health.marker.finder.search_radius_px, 30.0);
  EXPECT_EQ(c.health.marker.offset.side_m, -0.1);
}

TEST(Cycle, InputErrorsAreValues) {
  Bench b;
  CycleInput in;
  in.now_s = 10.0;
  CycleOutput out;
  EXPECT_EQ(b.cycle.update(in, out), CycleResult::no_holding);
  b.step(0.01);
  in.holding = b.image.holding();
  in.now_s = b.t - 1.0;
  EXPECT_EQ(b.cycle.update(in, out), CycleResult::time_backwards);
}

// ---- the camera pair a model belongs to (GigE Vision serial numbers)

FrameInput from(FrameInput f, const config::CameraSerials& cams) {
  f.cameras = cams;
  return f;
}

TEST(Cycle, TheCalibratedCameraPairPublishes) {
  const config::CameraSerials pair{"TDHSIM-L", "TDHSIM-R"};
  Bench b(true, "", false, pair);
  for (double s = 0.0; s < 0.5; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), pair));
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.cycle.camera_pair_changed());
}

TEST(Cycle, AnotherCameraPairPublishesNoResultsUntilTheOperatorConfirmsIt) {
  const config::CameraSerials calibrated{"TDHSIM-L", "TDHSIM-R"};
  const config::CameraSerials fitted{"TDHSIM-L", "21430077"};  // the right camera replaced
  Bench b(true, "", false, calibrated);
  for (double s = 0.0; s < 0.5; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), fitted));
  EXPECT_TRUE(b.cycle.camera_pair_changed());
  EXPECT_EQ(b.fault(), FaultCode::camera_pair_changed);
  EXPECT_TRUE(b.bit(n::bit_fault));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
  EXPECT_FALSE(b.bit(n::bit_target_in_reach));
  // Both cameras deliver: they are not reported lost.
  EXPECT_TRUE(b.bit(n::bit_camera_left_ok));
  EXPECT_TRUE(b.bit(n::bit_camera_right_ok));
  // The journal says why, once.
  bool said = false;
  for (double s = 0.0; s < 0.2; s += 1.0 / 30.0) {
    b.step(1.0 / 30.0, from(b.pipe(), fitted));
    for (const LogEvent& e : b.out.log)
      if (e.key == "camera pair" && e.text.find("not the calibrated TDHSIM-L / TDHSIM-R") != std::string::npos &&
          e.text.find("CONFIRM_CAMERAS") != std::string::npos)
        said = true;
  }
  EXPECT_TRUE(said);

  // The operator confirms the swap: the model is rewritten for the new pair.
  b.command(plc::Command::confirm_cameras);
  b.step(1.0 / 30.0, from(b.pipe(), fitted));
  EXPECT_EQ(b.cmd_state(), plc::CommandState::executing);
  ASSERT_TRUE(b.out.install.has_value());
  EXPECT_TRUE(b.out.install->cameras == fitted);
  EXPECT_TRUE(b.out.install->keep_notes);
  EXPECT_FALSE(b.bit(n::bit_results_valid));  // not before the file says so
  CycleInput installed;
  installed.install_error = "";
  b.step(1.0 / 30.0, from(b.pipe(), fitted), installed);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_TRUE(b.cycle.model_cameras() == fitted);
  for (double s = 0.0; s < 0.5; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), fitted));
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  // The old pair back is now the other pair.
  for (double s = 0.0; s < 0.2; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), calibrated));
  EXPECT_EQ(b.fault(), FaultCode::camera_pair_changed);
}

TEST(Cycle, ConfirmCamerasIsRefusedWithTheCalibratedPairOrUnknownCameras) {
  const config::CameraSerials pair{"TDHSIM-L", "TDHSIM-R"};
  Bench b(true, "", false, pair);
  b.track(0.3);  // frames without serials (shared memory): nothing to confirm
  b.command(plc::Command::confirm_cameras);
  b.step(0.01);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::not_allowed_now);
  for (double s = 0.0; s < 0.3; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), pair));
  b.command(plc::Command::confirm_cameras);
  b.step(0.01, from(b.pipe(), pair));
  EXPECT_EQ(b.cmd_state(), plc::CommandState::refused);
  EXPECT_EQ(b.cmd_error(), plc::CommandError::not_allowed_now);
  EXPECT_FALSE(b.out.install.has_value());
}

TEST(Cycle, AModelWithoutACameraPairIsNotChecked) {
  Bench b;  // a model file from before serials were recorded
  for (double s = 0.0; s < 0.5; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), {"A", "B"}));
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, ASourceWithoutSerialNumbersIsNotCheckedAgainstTheModelsPair) {
  // Shared memory, replays, OpenCV devices: no serials, nothing to compare.
  Bench b(true, "", false, {"TDHSIM-L", "TDHSIM-R"});
  for (double s = 0.0; s < 0.5; s += 1.0 / 30.0) b.step(1.0 / 30.0, b.pipe());
  EXPECT_FALSE(b.cycle.camera_pair_changed());
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, ConfirmCamerasRecordsThePairInAModelThatHasNone) {
  const config::CameraSerials pair{"21430001", "21430002"};
  Bench b;  // a model file without cameras: not checked, results valid
  for (double s = 0.0; s < 0.3; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), pair));
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  b.command(plc::Command::confirm_cameras);
  b.step(1.0 / 30.0, from(b.pipe(), pair));
  EXPECT_EQ(b.cmd_state(), plc::CommandState::executing);
  ASSERT_TRUE(b.out.install.has_value());
  EXPECT_TRUE(b.out.install->cameras == pair);
  EXPECT_TRUE(b.out.install->keep_notes);
  CycleInput installed;
  installed.install_error = "";
  b.step(1.0 / 30.0, from(b.pipe(), pair), installed);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_TRUE(b.cycle.model_cameras() == pair);
  // From now on another camera is a changed pair.
  for (double s = 0.0; s < 0.2; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), {"21430001", "99"}));
  EXPECT_EQ(b.fault(), FaultCode::camera_pair_changed);
}

TEST(Cycle, AFailedConfirmKeepsThePairChanged) {
  Bench b(true, "", false, {"A", "B"});
  for (double s = 0.0; s < 0.3; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), {"A", "C"}));
  b.command(plc::Command::confirm_cameras);
  b.step(1.0 / 30.0, from(b.pipe(), {"A", "C"}));
  ASSERT_TRUE(b.out.install.has_value());
  CycleInput failed;
  failed.install_error = "model.yaml: No space left on device";
  b.step(1.0 / 30.0, from(b.pipe(), {"A", "C"}), failed);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::failed);
  for (double s = 0.0; s < 0.2; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), {"A", "C"}));
  EXPECT_TRUE(b.cycle.model_cameras() == (config::CameraSerials{"A", "B"}));
  EXPECT_FALSE(b.bit(n::bit_results_valid));
}

TEST(Cycle, AnAcceptedCalibrationRecordsTheSweepsCameraPair) {
  const config::CameraSerials old_pair{"OLD-L", "OLD-R"};
  const config::CameraSerials fitted{"NEW-L", "NEW-R"};
  Bench b(true, "", false, old_pair);
  for (double s = 0.0; s < 0.3; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), fitted));
  EXPECT_EQ(b.fault(), FaultCode::camera_pair_changed);
  b.command(plc::Command::calib_start, 80);
  b.step(0.01);
  for (int i = 0; i < 30; ++i) b.step(1.0 / 30.0, from(led_frame(b.t + 1.0 / 30.0 - 0.05, i), fitted));
  b.step(0.1);
  b.command(plc::Command::calib_done);
  b.step(0.01);
  ASSERT_TRUE(b.out.solve.has_value());
  vision::CalibrationOutcome o;
  o.model = true_model();
  o.refined = o.model->figures;
  CycleInput done;
  done.solve = std::make_pair(b.out.solve->id, o);
  b.step(0.01, std::nullopt, done);
  b.command(plc::Command::calib_accept);
  b.step(0.01);
  ASSERT_TRUE(b.out.install.has_value());
  EXPECT_TRUE(b.out.install->cameras == fitted);
  EXPECT_FALSE(b.out.install->keep_notes);
  CycleInput installed;
  installed.install_error = "";
  b.step(0.01, std::nullopt, installed);
  EXPECT_EQ(b.cmd_state(), plc::CommandState::completed);
  EXPECT_TRUE(b.cycle.model_cameras() == fitted);
  for (double s = 0.0; s < 0.5; s += 1.0 / 30.0) b.step(1.0 / 30.0, from(b.pipe(), fitted));
  EXPECT_EQ(b.fault(), FaultCode::none);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, TheDriversDroppedImageCountsArePublishedAndWrap) {
  Bench b;
  FrameInput f = b.pipe();
  f.images_unpaired = 70000;  // 70000 mod 65536
  f.images_incomplete = 12;
  b.step(1.0 / 30.0, f);
  EXPECT_EQ(b.value(n::camera_images_unpaired), 4464);
  EXPECT_EQ(b.value(n::camera_images_incomplete), 12);
}

// The job's pipe size (holding pipe_diameter): the PLC writes it, the cycle
// asks the runner for a locator of that size, publishes no results until it
// is in use, then echoes it as pipe_diameter_active; the diameter check
// compares with the new size from then on.
TEST(Cycle, APipeSizeFromThePlcRebuildsTheLocatorOffTheLoopAndIsEchoed) {
  Bench b;
  b.track(0.5);
  EXPECT_FALSE(b.out.build_locator_m.has_value());
  EXPECT_NEAR(b.value(n::pipe_diameter_active), 0.073, 1e-9);  // detect.pipe.diameter_m
  ASSERT_TRUE(b.bit(n::bit_results_valid));

  b.write(n::pipe_diameter, 0.0889);
  b.step(1.0 / 30.0, b.pipe());
  ASSERT_TRUE(b.out.build_locator_m.has_value());
  EXPECT_NEAR(*b.out.build_locator_m, 0.0889, 1e-9);
  EXPECT_NEAR(b.cycle.requested_pipe_diameter_m(), 0.0889, 1e-9);
  // While it is being built: no results, the old size still echoed, and
  // the build is asked for once.
  for (int i = 0; i < 5; ++i) {
    b.step(1.0 / 30.0, b.pipe());
    EXPECT_FALSE(b.out.build_locator_m.has_value());
    EXPECT_FALSE(b.bit(n::bit_results_valid));
    EXPECT_FALSE(b.bit(n::bit_target_in_reach));
    EXPECT_NEAR(b.value(n::pipe_diameter_active), 0.073, 1e-9);
  }
  CycleInput built;
  built.locator_built_m = 0.0889;
  FrameInput f = b.pipe();
  f.pipe->diameter_m = 0.0889;
  b.step(1.0 / 30.0, f, built);
  EXPECT_NEAR(b.value(n::pipe_diameter_active), 0.0889, 1e-9);
  EXPECT_NEAR(b.cycle.pipe_diameter_m(), 0.0889, 1e-9);
  for (int i = 0; i < 30; ++i) {
    f = b.pipe();
    f.pipe->diameter_m = 0.0889;
    b.step(1.0 / 30.0, f);
  }
  EXPECT_TRUE(b.bit(n::bit_results_valid));
  // The 88.9 mm pipe measured as 88.9 mm is no drift of the model.
  EXPECT_NEAR(b.cycle.diameter().median, 1.0, 1e-9);
  EXPECT_FALSE(b.bit(n::bit_model_degraded));
}

TEST(Cycle, APipeSizeChangedWhileItsLocatorIsBuiltIsBuiltNext) {
  Bench b;
  b.track(0.2);
  b.write(n::pipe_diameter, 0.1143);
  b.step(0.01);
  ASSERT_TRUE(b.out.build_locator_m.has_value());
  b.write(n::pipe_diameter, 0.127);
  b.step(0.01);
  EXPECT_FALSE(b.out.build_locator_m.has_value());  // one build at a time
  CycleInput built;
  built.locator_built_m = 0.1143;
  b.step(0.01, std::nullopt, built);
  EXPECT_NEAR(b.value(n::pipe_diameter_active), 0.1143, 1e-9);
  ASSERT_TRUE(b.out.build_locator_m.has_value());  // the newer size, at once
  EXPECT_NEAR(*b.out.build_locator_m, 0.127, 1e-9);
  b.track(0.2);
  EXPECT_FALSE(b.bit(n::bit_results_valid));  // 127 mm asked for, 114.3 mm in use
}

TEST(Cycle, APipeSizeOutsideTheContractRangeIsRefusedWithIllegalValue) {
  Bench b;
  for (double v : {0.04, 0.2}) {
    const plc::WriteResult r = b.image.write_holding_value(n::pipe_diameter, v, 0);
    EXPECT_EQ(r.status, plc::WriteStatus::illegal_value) << v;  // Modbus exception 03
  }
  b.track(0.2);
  EXPECT_FALSE(b.out.build_locator_m.has_value());
  EXPECT_NEAR(b.value(n::pipe_diameter_active), 0.073, 1e-9);
  EXPECT_TRUE(b.bit(n::bit_results_valid));
}

TEST(Cycle, ContrastExposureAndTheMeasuredDiameterArePublishedPerFrame) {
  Bench b;
  FrameInput f = b.pipe();
  f.pipe->contrast_dn = 41.6f;
  f.pipe->exposure = std::array{vision::ExposureState::ok, vision::ExposureState::over};
  f.pipe->measured_diameter_m = 0.0731;
  b.step(1.0 / 30.0, f);
  EXPECT_EQ(b.value(n::band_contrast), 42);
  EXPECT_EQ(b.value(n::exposure_left), static_cast<double>(vision::ExposureState::ok));
  EXPECT_EQ(b.value(n::exposure_right), static_cast<double>(vision::ExposureState::over));
  EXPECT_NEAR(b.value(n::pipe_diameter_measured), 0.0731, 1e-9);
  // A stand of another size: no pipe, but its size and the contrast are there.
  f = b.pipe();
  f.pipe->found = false;
  f.pipe->why = "wrong_diameter: no pipe of 73.0 mm: the pipe in the workspace measures 88.7 mm (410 points)";
  f.pipe->contrast_dn = 300.0f;  // saturates at 254 (255 is the CAN signal's invalid code)
  f.pipe->exposure = std::array{vision::ExposureState::under, vision::ExposureState::under};
  f.pipe->measured_diameter_m = 0.0887;
  b.step(1.0 / 30.0, f);
  EXPECT_EQ(b.value(n::band_contrast), 254);
  EXPECT_EQ(b.value(n::exposure_left), static_cast<double>(vision::ExposureState::under));
  EXPECT_NEAR(b.value(n::pipe_diameter_measured), 0.0887, 1e-9);
  EXPECT_FALSE(b.valid(n::grab_x));
  // Images that could not be read: nothing measured.
  f = b.pipe();
  f.pipe = PipeObservation{};
  f.pipe->why = "bad_image: left image: 1x1 px";
  b.step(1.0 / 30.0, f);
  EXPECT_FALSE(b.valid(n::band_contrast));
  EXPECT_FALSE(b.valid(n::exposure_left));
  EXPECT_FALSE(b.valid(n::exposure_right));
  EXPECT_FALSE(b.valid(n::pipe_diameter_measured));
}

}  // namespace
}  // namespace tdh::service
