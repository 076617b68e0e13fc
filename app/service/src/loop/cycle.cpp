#include "tdh/service/cycle.hpp"

#include "tdh/config/samples_csv.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/service/calibration_solver.hpp"
#include "tdh/service/setpoints.hpp"
#include "tdh/vision/geometry.hpp"
#include "tdh/vision/triangulation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <tuple>

namespace tdh::service {

namespace names = plc::names;
using plc::Command;
using plc::CommandError;
using plc::FaultCode;
using S = vision::CalibrationState;

namespace {

plc::CalibPhase phase_of(vision::CalibrationState s) {
  switch (s) {
    case S::idle: return plc::CalibPhase::idle;
    case S::collecting: return plc::CalibPhase::collecting;
    case S::solving: return plc::CalibPhase::solving;
    case S::completed: return plc::CalibPhase::awaiting_decision;
    case S::failed: return plc::CalibPhase::failed;
    case S::accepted: return plc::CalibPhase::accepted;
    case S::rejected: return plc::CalibPhase::rejected;
    case S::aborted: return plc::CalibPhase::aborted;
  }
  return plc::CalibPhase::idle;
}

LogEvent line(spdlog::level::level_enum level, std::string text) { return {LogKind::line, level, {}, std::move(text)}; }
LogEvent change(std::string key, std::string value, spdlog::level::level_enum level = spdlog::level::info) {
  return {LogKind::change, level, std::move(key), std::move(value)};
}
LogEvent repeat(std::string key, std::string text, spdlog::level::level_enum level = spdlog::level::warn) {
  return {LogKind::repeat, level, std::move(key), std::move(text)};
}

std::string mm(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f mm", m * 1e3);
  return b;
}

std::string ms(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f ms", s * 1e3);
  return b;
}

// What the model file records of a calibration beside the model.
config::ModelNotes notes_of(const vision::CalibrationOutcome& o) {
  config::ModelNotes n;
  n.choice = o.choice;
  n.choice_reason = o.choice_reason;
  n.arm_uncertainty_m = o.arm_uncertainty_m;
  n.arm_poly = o.arm_poly;
  return n;
}

std::string px(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f px", v);
  return b;
}

}  // namespace

const char* to_string(CycleResult r) {
  switch (r) {
    case CycleResult::ok: return "ok";
    case CycleResult::no_holding: return "no holding snapshot";
    case CycleResult::time_backwards: return "time went backwards";
  }
  return "unknown";
}

Cycle::Cycle(const ServiceConfig& cfg, plc::HandshakeConfig handshake, int counter_bits,
             std::optional<vision::StereoModel> model, bool model_file_error, config::CameraSerials model_cameras,
             config::ModelNotes model_notes)
    : cfg_(cfg),
      handshake_(handshake),
      encoders_(cfg.filter.encoders),
      encoder_clock_([&] {
        vision::EncoderClockConfig ec = cfg.filter.encoder_clock;
        ec.counter_bits = counter_bits;
        return ec;
      }()),
      filter_(cfg.filter.grab),
      epipolar_(cfg.health.epipolar),
      diameter_(cfg.health.diameter, 1.0),
      taper_(cfg.health.taper, 0.0),
      scene_(cfg.health.scene.monitor),
      marker_left_(cfg.health.marker.drift, 0.0),
      marker_right_(cfg.health.marker.drift, 0.0),
      model_file_error_(model_file_error),
      model_cameras_(std::move(model_cameras)),
      model_notes_(std::move(model_notes)),
      pipe_diameter_m_(cfg.detect.pipe.pipe_diameter_m),
      requested_diameter_m_(cfg.detect.pipe.pipe_diameter_m) {
  session_ = make_session(cfg_.calibration.session);
  if (model) {
    CycleOutput ignored;
    activate(*model, ignored);
  }
}

vision::RefineOptions Cycle::refine_options() const {
  vision::RefineOptions ro;
  ro.estimate_k2 = cfg_.calibration.estimate_k2;
  ro.estimate_arm_sag = cfg_.calibration.estimate_arm_sag;
  ro.arm_sag_reference_d2_m = cfg_.robot.geometry.limits.d2_max_m;
  return ro;
}

void Cycle::set_survey(std::vector<SurveyPose> poses) {
  reference_ = std::make_unique<ReferenceStep>(std::move(poses), cfg_.calibration.reference,
                                               cfg_.calibration.session.led_heights_m, cfg_.robot.geometry);
}

std::unique_ptr<vision::CalibrationSession> Cycle::make_session(const vision::CalibrationSessionConfig& sc) {
  const vision::RefineOptions ro = refine_options();
  // The solver is made when the session starts, from the image size of the
  // frames seen by then.
  return std::make_unique<vision::CalibrationSession>(
      sc, [this, ro] { return std::make_unique<StereoCalibrationSolver>(image_size_, ro); });
}

void Cycle::activate(const vision::StereoModel& m, CycleOutput& out) {
  model_ = m;
  image_size_ = m.image;
  fundamental_ = vision::fundamental_matrix(m);
  filter_.reset();
  epipolar_.reset();
  diameter_.reset();
  taper_.reset();
  scene_.reset();
  marker_left_.reset();
  marker_right_.reset();
  out.activated = m;
}

void Cycle::add_encoders(const std::vector<EncoderReading>& readings) {
  for (const EncoderReading& r : readings) {
    vision::EncoderSample s;
    s.joints = r.joints;
    s.counter = r.counter;
    s.time_s = encoder_clock_.stamp(r.rx_time_s, r.counter, r.plc_time_s);
    encoders_.push(s);
  }
}

FrameTask Cycle::task_for(double capture_time_s, const plc::BlockSnapshot& holding) const {
  FrameTask t;
  const vision::EncoderAt q = encoders_.at(capture_time_s);
  t.joints_ok = q.ok();
  if (q.ok()) t.joints = q.joints;
  if (session_->state() == S::collecting || (reference_ && reference_->active())) {
    // Calibration mode: the LEDs instead of the pipe (thesis 3.6.2).
    t.kind = DetectKind::leds;
    t.expected_leds = static_cast<int>(session_->config().led_heights_m.size());
    return t;
  }
  if (!model_ || !q.ok()) return t;
  t.kind = DetectKind::pipe;
  t.theta1_rad = q.joints.theta1_rad;
  const plc::Decoded h0 = holding.get(names::gripper_height);
  t.plane_height_m = h0.valid() ? h0.value : 0.0;
  const auto& mk = cfg_.health.marker;
  t.marker = mk.enabled &&
             vision::predict_marker(*model_, cfg_.robot.geometry, q.joints, mk.offset, mk.finder).ok();
  return t;
}

CycleResult Cycle::update(const CycleInput& in, CycleOutput& out) {
  out = CycleOutput{};
  out.now_s = in.now_s;
  if (!in.holding) return CycleResult::no_holding;
  if (in.now_s < last_now_s_) return CycleResult::time_backwards;
  last_now_s_ = in.now_s;
  const double t = in.now_s;

  if (in.internal_error) {
    if (!internal_error_) out.log.push_back(line(spdlog::level::err, "internal error: " + *in.internal_error));
    internal_error_ = in.internal_error;
  }
  if (in.install_error) on_install_done(*in.install_error, out);

  const auto req = handshake_.on_holding(*in.holding, t);
  const bool link = handshake_.plc_link_ok(t);
  out.log.push_back(change("plc link", link ? "yes" : "no", link ? spdlog::level::info : spdlog::level::warn));
  const plc::Decoded h0 = in.holding->get(names::gripper_height);
  gripper_height_m_ = h0.valid() ? h0.value : 0.0;
  const plc::Decoded rp = in.holding->get(names::reference_pose);
  reference_pose_ = rp.valid() ? static_cast<int>(rp.value) : 0;
  follow_pipe_size(*in.holding, in.locator_built_m, out);
  if (req) handle_command(*req, t, out);

  if (in.solve) on_solve_done(in.solve->first, in.solve->second, out);
  if (in.frame) process_frame(*in.frame, t, out);
  if (in.scene && model_ && session_->state() != S::collecting) feed_scene(*in.scene, out);
  if (!pending_calib_.empty()) drain_calibration_frames(t, false, out);
  publish(t, in.frame.has_value(), in.camera_configured, out);
  return CycleResult::ok;
}

// The job's pipe size: the PLC's pipe_diameter (the register map validates
// it, exception 03 outside its range; never written: detect.pipe.diameter_m).
// The locator for another size precomputes its band widths over both images
// (tens of ms), so the runner builds it on a worker while the loop goes on;
// results wait until the locator in use is of the size asked for.
void Cycle::follow_pipe_size(const plc::BlockSnapshot& holding, const std::optional<double>& built_m,
                             CycleOutput& out) {
  constexpr double same_m = 5e-5;  // the register's resolution is 0.1 mm
  if (built_m) {
    locator_in_flight_m_.reset();
    if (std::abs(*built_m - pipe_diameter_m_) > same_m) {
      out.log.push_back(line(spdlog::level::info, fmt::format("pipe size: the detector looks for {:.1f} mm pipe now "
                                                              "(was {:.1f} mm)",
                                                              *built_m * 1e3, pipe_diameter_m_ * 1e3)));
      pipe_diameter_m_ = *built_m;
      // The diameter's window and the grab point's track were of the other size.
      diameter_.reset();
      taper_.reset();
      filter_.reset();
    }
  }
  const plc::Decoded d = holding.get(names::pipe_diameter);
  const double want = d.valid() ? d.value : cfg_.detect.pipe.pipe_diameter_m;
  if (std::abs(want - requested_diameter_m_) > same_m)
    out.log.push_back(line(spdlog::level::info,
                           fmt::format("pipe size: {:.1f} mm asked for{} (was {:.1f} mm)", want * 1e3,
                                       d.valid() ? " by the PLC (pipe_diameter)" : " (detect.pipe.diameter_m)",
                                       requested_diameter_m_ * 1e3)));
  requested_diameter_m_ = want;
  if (!locator_in_flight_m_ && std::abs(want - pipe_diameter_m_) > same_m) {
    locator_in_flight_m_ = want;
    out.build_locator_m = want;
  }
}

bool Cycle::size_pending() const { return std::abs(requested_diameter_m_ - pipe_diameter_m_) > 5e-5; }

void Cycle::on_install_done(const std::string& error, CycleOutput& out) {
  if (!install_seq_) return;
  const std::uint16_t seq = *install_seq_;
  install_seq_.reset();
  if (!error.empty()) {
    out.log.push_back(line(spdlog::level::err, "model install: " + error));
    install_cameras_.reset();
    install_confirms_ = false;
    model_file_error_ = true;
    handshake_.failed(seq, CommandError::execution_failed);
    return;
  }
  const config::CameraSerials cameras = install_cameras_.value_or(config::CameraSerials{});
  install_cameras_.reset();
  if (install_confirms_) {
    // CONFIRM_CAMERAS: the same model, now recorded for the cameras fitted.
    install_confirms_ = false;
    model_file_error_ = false;
    const config::CameraSerials model_cameras_before = model_cameras_;
    model_cameras_ = cameras;
    pair_changed_ = false;
    handshake_.completed(seq);
    out.log.push_back(line(spdlog::level::warn,
                           "camera pair " + cameras.left + " / " + cameras.right + " confirmed by the operator" +
                               (model_cameras_before.known()
                                    ? " in place of " + model_cameras_before.left + " / " + model_cameras_before.right
                                    : "") +
                               ": the model is kept for them and records them"));
    return;
  }
  const vision::StereoModel* m = session_->pending_model();
  if (!m) {  // the session moved on meanwhile (cannot happen: commands wait for the install)
    handshake_.failed(seq, CommandError::execution_failed);
    return;
  }
  model_file_error_ = false;
  model_cameras_ = cameras;
  model_notes_ = notes_of(*session_->outcome());
  model_notes_.cameras = cameras;
  pair_changed_ = false;
  activate(*m, out);
  session_->accept();
  handshake_.completed(seq);
  out.log.push_back(change("calibration", "accepted; model installed"));
}

void Cycle::on_solve_done(std::uint64_t id, vision::CalibrationOutcome outcome, CycleOutput& out) {
  if (reference_job_ && id == *reference_job_) {
    on_reference_solved(std::move(outcome), out);
    return;
  }
  session_->finish(id, std::move(outcome));
  const auto& o = session_->outcome();
  if (session_->state() == S::completed) {
    const auto f = o->headline();
    out.log.push_back(line(spdlog::level::info, "calibration: completed; held-out mean " + mm(f->mae_ed_m) + ", max " +
                                                    mm(f->max_ed_m) + " over " +
                                                    std::to_string(f->holdout_samples) + " points"));
    if (!o->choice.empty())
      out.log.push_back(line(spdlog::level::info,
                             "calibration: proposes " + o->choice + " (" + o->choice_reason + ")" +
                                 (std::isfinite(o->arm_uncertainty_m)
                                      ? "; arm model uncertainty " + mm(o->arm_uncertainty_m)
                                      : std::string()) +
                                 (o->message.empty() ? std::string() : "; " + o->message)));
    handshake_.completed(done_seq_);
    out.log.push_back(change("calibration", "awaiting decision"));
  } else if (session_->state() == S::failed) {
    handshake_.failed(done_seq_, CommandError::execution_failed);
    out.log.push_back(change("calibration", "failed: " + (o ? o->message : std::string()), spdlog::level::warn));
  }
}

void Cycle::handle_command(const plc::CommandRequest& req, double now_s, CycleOutput& out) {
  out.log.push_back(line(spdlog::level::info, "command: " + std::string(plc::to_string(req.command)) + " (seq " +
                                                  std::to_string(req.seq) + ", param " + std::to_string(req.param) +
                                                  ")"));
  using R = vision::CommandResult;
  switch (req.command) {
    case Command::calib_start: {
      if (session_->state() == S::collecting || session_->state() == S::solving || install_seq_ || reference_seq_) {
        handshake_.refuse(req.seq, CommandError::busy);
        return;
      }
      pending_calib_.clear();
      auto sc = cfg_.calibration.session;
      if (req.param > 0) {
        // The parameter counts samples (LED detections); the session counts frames.
        const long leds = static_cast<long>(sc.led_heights_m.size());
        sc.target_frames = (req.param + leds - 1) / leds;
        sc.min_fit_frames = std::min<long>(sc.min_fit_frames, std::max<long>(10, sc.target_frames / 2));
      }
      session_ = make_session(sc);
      session_->start();
      reference_fault_ = false;
      handshake_.completed(req.seq);
      out.log.push_back(change("calibration", "collecting"));
      return;
    }
    case Command::calib_done: {
      drain_calibration_frames(now_s, true, out);
      if (session_->done() != R::ok) {
        handshake_.refuse(req.seq, CommandError::not_allowed_now);
        return;
      }
      out.save_samples = samples_csv();
      if (session_->state() == S::failed) {
        handshake_.failed(req.seq, CommandError::execution_failed);
        out.log.push_back(
            change("calibration", std::string("failed: ") + session_->outcome()->message, spdlog::level::warn));
        return;
      }
      handshake_.executing(req.seq);
      done_seq_ = req.seq;
      out.solve = session_->take_job();
      out.log.push_back(change("calibration", "solving"));
      return;
    }
    case Command::calib_accept: {
      const vision::StereoModel* m = session_->pending_model();
      if (!m || install_seq_ || reference_seq_) {
        handshake_.refuse(req.seq, install_seq_ || reference_seq_ ? CommandError::busy : CommandError::not_allowed_now);
        return;
      }
      // Two atomic file writes with fsyncs (model_store.hpp) on the runner's
      // worker, so the loop keeps publishing with the old model meanwhile.
      handshake_.executing(req.seq);
      install_seq_ = req.seq;
      // The model belongs to the cameras that took the sweep's images.
      install_cameras_ = seen_;
      install_confirms_ = false;
      out.install = InstallAction{*m, req.seq, seen_, false, notes_of(*session_->outcome())};
      return;
    }
    case Command::confirm_cameras: {
      // Only when other cameras than the model's deliver, both known; or to
      // record the pair in a model file that has none (written before serial
      // numbers were recorded, or by tdh-calib).
      if (install_seq_) {
        handshake_.refuse(req.seq, CommandError::busy);
        return;
      }
      if (!model_ || !seen_.known() || (model_cameras_.known() && !pair_changed_)) {
        handshake_.refuse(req.seq, CommandError::not_allowed_now);
        return;
      }
      handshake_.executing(req.seq);
      install_seq_ = req.seq;
      install_cameras_ = seen_;
      install_confirms_ = true;
      out.install = InstallAction{*model_, req.seq, seen_, true, {}};
      return;
    }
    case Command::calib_reject:
      if (session_->reject() != R::ok) {
        handshake_.refuse(req.seq, CommandError::not_allowed_now);
        return;
      }
      handshake_.completed(req.seq);
      out.log.push_back(change("calibration", "rejected"));
      return;
    case Command::calib_reference:
      handle_reference(req, out);
      return;
    case Command::calib_abort:
      if (reference_seq_) {
        // Stops the reference step only: the proposal it started from stays.
        reference_->stop();
        reference_job_.reset();
        handshake_.failed(*reference_seq_, CommandError::aborted);
        reference_seq_.reset();
        handshake_.completed(req.seq);
        out.log.push_back(change("reference", "aborted"));
        return;
      }
      pending_calib_.clear();
      session_->abort();
      handshake_.completed(req.seq);
      out.log.push_back(change("calibration", "aborted"));
      return;
    case Command::reset_faults:
      // The latched faults: a model file that could not be read or written,
      // and an internal error. A condition still present sets its fault again.
      model_file_error_ = false;
      internal_error_.reset();
      reference_fault_ = false;
      handshake_.completed(req.seq);
      return;
    case Command::none:
      return;
  }
}

// CALIB_REFERENCE: the surveyed reference poses over the registers (thesis
// 6.2.2). It re-solves the sweep of the session's last calibration, so it
// needs one since start; the PLC then holds the tool at each pose.
void Cycle::handle_reference(const plc::CommandRequest& req, CycleOutput& out) {
  const S st = session_->state();
  if (install_seq_ || st == S::collecting || st == S::solving) {
    handshake_.refuse(req.seq, CommandError::busy);
    return;
  }
  if (!reference_ || reference_->poses() == 0) {
    handshake_.refuse(req.seq, CommandError::not_allowed_now);
    out.log.push_back(line(spdlog::level::warn, "CALIB_REFERENCE refused: no survey (calibration.reference.survey_file)"));
    return;
  }
  if (session_->samples().empty() || !(st == S::completed || st == S::accepted || st == S::rejected)) {
    handshake_.refuse(req.seq, CommandError::not_allowed_now);
    out.log.push_back(line(spdlog::level::warn, "CALIB_REFERENCE refused: it re-solves the sweep of a calibration, "
                                                "and none was solved since start (CALIB_START, sweep, CALIB_DONE)"));
    return;
  }
  if (req.param > reference_->poses()) {
    handshake_.refuse(req.seq, CommandError::parameter_out_of_range);
    out.log.push_back(line(spdlog::level::warn, fmt::format("CALIB_REFERENCE refused: {} poses asked for, the survey "
                                                            "file has {}",
                                                            req.param, reference_->poses())));
    return;
  }
  reference_->start(req.param);
  reference_fault_ = false;
  reference_ran_ = true;
  reference_job_.reset();
  reference_seq_ = req.seq;
  handshake_.executing(req.seq);
  out.log.push_back(change("reference", fmt::format("recording {} surveyed poses", reference_->wanted())));
}

void Cycle::feed_reference(const LedObservation& leds, const vision::EncoderAt& q, CycleOutput& out) {
  if (!q.ok()) return;
  const auto v = reference_->add(reference_pose_, q.joints, leds.left_px, leds.right_px);
  if (v == ReferenceStep::Verdict::refused) {
    fail_reference(reference_->why(), out);
    return;
  }
  if (v == ReferenceStep::Verdict::recorded)
    out.log.push_back(line(spdlog::level::info, fmt::format("reference pose {} recorded ({} of {})",
                                                            reference_->last_recorded(), reference_->recorded(),
                                                            reference_->wanted())));
  if (reference_->complete()) start_reference_solve(out);
}

void Cycle::start_reference_solve(CycleOutput& out) {
  const std::vector<vision::ReferencePoint> pts = reference_->points();
  reference_->stop();
  const vision::ReferenceFit fit = vision::fit_arm_polynomial(pts, cfg_.robot.geometry);
  if (!fit.ok) {
    fail_reference(fit.reason, out);
    return;
  }
  SurveyedReference ref{fit.poly, pts, fit.lopo_rms_m, cfg_.calibration.reference.bound_m};
  auto solver = std::make_shared<StereoCalibrationSolver>(image_size_, refine_options(), std::move(ref));
  auto fit_p = std::make_shared<std::vector<vision::CalibrationPoint>>();
  auto hold_p = std::make_shared<std::vector<vision::CalibrationPoint>>();
  for (const auto& p : session_->samples()) (p.holdout ? hold_p : fit_p)->push_back(p);
  // Its own id space: never one of the session's jobs.
  const std::uint64_t id = (std::uint64_t{1} << 63) | ++reference_jobs_;
  reference_job_ = id;
  out.solve = vision::SolveJob{id, std::move(solver), std::move(fit_p), std::move(hold_p)};
  out.log.push_back(change("reference", fmt::format("{} poses recorded ({} points); arm-error polynomial of order {}{}, "
                                                    "fit RMS {:.2f} mm, leave-one-pose-out {:.2f} mm; re-solving the sweep",
                                                    fit.poses, fit.points, fit.poly.order,
                                                    !fit.poly.has_lean() ? "" : fit.poly.has_varying_lean() ? " with the tool's lean varying with the joints" : " with the tool's lean",
                                                    fit.fit_rms_m * 1e3, fit.lopo_rms_m * 1e3)));
}

void Cycle::on_reference_solved(vision::CalibrationOutcome outcome, CycleOutput& out) {
  reference_job_.reset();
  if (!reference_seq_) return;  // aborted meanwhile
  if (!outcome.ok()) {
    fail_reference(outcome.message.empty() ? std::string(vision::to_string(outcome.failure)) : outcome.message, out);
    return;
  }
  const auto f = outcome.headline();
  if (f && f->mae_ed_m > cfg_.calibration.session.max_mae_m) {
    fail_reference("the re-solved model's accuracy test: mean error " + mm(f->mae_ed_m) + " over " +
                       mm(cfg_.calibration.session.max_mae_m),
                   out);
    return;
  }
  const std::string text =
      fmt::format("reference: proposes {} ({}); reference points mean {}, max {}; held-out mean {}, max {} over {} "
                  "points{}; awaiting CALIB_ACCEPT",
                  outcome.choice, outcome.choice_reason, mm(outcome.arm_poly->reference_mae_m),
                  mm(outcome.arm_poly->reference_max_m), mm(f->mae_ed_m), mm(f->max_ed_m), f->holdout_samples,
                  outcome.message.empty() ? std::string() : "; " + outcome.message);
  // The reference points clearly worse than the hold-out: the journal warns.
  const bool warn = outcome.message.find("not modelled") != std::string::npos;
  if (session_->propose(std::move(outcome)) != vision::CommandResult::ok) {
    fail_reference("the calibration it re-solved is no longer there", out);
    return;
  }
  handshake_.completed(*reference_seq_);
  reference_seq_.reset();
  out.log.push_back(line(warn ? spdlog::level::warn : spdlog::level::info, text));
  out.log.push_back(change("calibration", "awaiting decision"));
}

void Cycle::fail_reference(const std::string& why, CycleOutput& out) {
  if (reference_) reference_->stop();
  reference_job_.reset();
  reference_fault_ = true;
  if (reference_seq_) handshake_.failed(*reference_seq_, CommandError::execution_failed);
  reference_seq_.reset();
  out.log.push_back(line(spdlog::level::warn, "reference refused: " + why + "; the proposal and the model are unchanged"));
  out.log.push_back(change("reference", "refused"));
}

std::optional<SamplesAction> Cycle::samples_csv() const {
  const auto& samples = session_->samples();
  if (samples.empty()) return std::nullopt;
  SamplesAction a;
  const std::vector<std::string> extra{"frame", "led", "theta3", "time"};
  a.fit_csv = config::samples_csv_header(extra);
  a.holdout_csv = a.fit_csv;
  for (const auto& p : samples) {
    // The same fields the solver fits (to_sample), in the CSV's row.
    const vision::CalibrationSample cs = to_sample(p);
    const config::SampleRow row{cs.p0, cs.theta1_rad, cs.left_px, cs.right_px, cs.d2_m};
    config::append_sample_row(p.holdout ? a.holdout_csv : a.fit_csv, row,
                              {static_cast<double>(p.frame), static_cast<double>(p.led), p.joints.theta3_rad, p.time_s});
  }
  a.samples = samples.size();
  return a;
}

// Mean distance of the matched LEDs to their epipolar lines under the
// active model, in ideal pixels (thesis 4.2.2).
double Cycle::led_epipolar_px(const LedObservation& leds) const {
  double sum = 0.0;
  for (std::size_t i = 0; i < leds.left_px.size(); ++i) {
    const vision::Vec2 l = vision::undistort_observed(*model_, vision::CameraSide::left, leds.left_px[i]);
    const vision::Vec2 r = vision::undistort_observed(*model_, vision::CameraSide::right, leds.right_px[i]);
    const Eigen::Vector3d ln = fundamental_ * l.homogeneous();
    sum += std::abs(ln.dot(r.homogeneous())) / ln.head<2>().norm();
  }
  return leds.left_px.empty() ? NAN : sum / static_cast<double>(leds.left_px.size());
}

void Cycle::feed_scene(const vision::StereoConsistency& s, CycleOutput& out) {
  if (!s.has_verdict()) {
    out.log.push_back(repeat("scene check", std::string("no verdict: ") + s.reason, spdlog::level::debug));
    return;
  }
  const auto ch = scene_.add(s.median_abs_px);
  if (ch == vision::EpipolarChange::became_degraded)
    out.log.push_back(line(spdlog::level::warn,
                           "model degraded: scene points are " + px(scene_.status().median_px) +
                               " off their epipolar lines (median of " + std::to_string(scene_.status().frames) +
                               " checks; offset " + px(s.field_offset_px) + ", slope " + px(s.field_slope_px) +
                               "): a camera tilted or rolled in its mount? recalibrate"));
  else if (ch == vision::EpipolarChange::recovered)
    out.log.push_back(line(spdlog::level::info, "scene points on their epipolar lines again: " +
                                                    px(scene_.status().median_px)));
}

void Cycle::feed_diameter(double ratio, CycleOutput& out) {
  const auto ch = diameter_.add(ratio);
  const std::string pct = fmt::format("{:+.1f} %", (diameter_.status().median - 1.0) * 100.0);
  if (ch == vision::DriftChange::became_drifted)
    out.log.push_back(line(spdlog::level::warn, "model degraded: the pipe's measured diameter is off by " + pct +
                                                    " (median of " + std::to_string(diameter_.status().samples) +
                                                    " pipes): a camera turned in its mount? recalibrate"));
  else if (ch == vision::DriftChange::recovered)
    out.log.push_back(line(spdlog::level::info, "pipe diameter consistent again: off by " + pct));
}

// The pipe's taper: a camera rolled about its optical axis tilts the fitted
// depth along the pipe, so the diameter measured at its two ends differs
// (vision::PipeResult::taper_per_m). A roll barely moves the gripper marker
// near the image centre, where the gripper tracks the pipe; this sees it.
void Cycle::feed_taper(double per_m, CycleOutput& out) {
  const auto ch = taper_.add(per_m);
  const std::string pct = fmt::format("{:+.2f} % per metre", taper_.status().median * 100.0);
  if (ch == vision::DriftChange::became_drifted)
    out.log.push_back(line(spdlog::level::warn, "model degraded: the pipe's measured diameter changes by " + pct +
                                                    " along it (median of " + std::to_string(taper_.status().samples) +
                                                    " pipes): a camera rolled in its mount? recalibrate"));
  else if (ch == vision::DriftChange::recovered)
    out.log.push_back(line(spdlog::level::info, "pipe diameter even along the pipe again: " + pct));
}

// Each camera's offset of the gripper marker (found - predicted): a camera
// turned in its mount moves its own image of the marker, by about f * angle
// for a tilt or a pan (thesis 4.2.2), and forward kinematics says where the
// marker is, so the camera is named.
void Cycle::feed_marker(const vision::MarkerCheck& m, CycleOutput& out) {
  if (!m.ok()) {
    out.log.push_back(repeat("gripper marker", "not used: " + m.why, spdlog::level::debug));
    return;
  }
  for (auto [mon, side, name] : {std::tuple{&marker_left_, &m.left, "left"}, std::tuple{&marker_right_, &m.right, "right"}}) {
    const auto ch = mon->add(side->offset_px.norm());
    const auto& st = mon->status();
    if (ch == vision::DriftChange::became_drifted)
      out.log.push_back(line(spdlog::level::warn,
                             fmt::format("model degraded: the gripper marker is {:.1f} px off in the {} camera (median of "
                                         "{}; this frame {:+.1f}, {:+.1f} px, epipolar residual {:.1f} px): the {} "
                                         "camera turned in its mount? recalibrate",
                                         st.median, name, st.samples, side->offset_px.x(), side->offset_px.y(),
                                         m.epipolar_px, name)));
    else if (ch == vision::DriftChange::recovered)
      out.log.push_back(line(spdlog::level::info, fmt::format("gripper marker where predicted again in the {} camera: "
                                                              "{:.1f} px off (median of {})",
                                                              name, st.median, st.samples)));
  }
}

void Cycle::feed_epipolar(double residual_px, CycleOutput& out) {
  const auto ch = epipolar_.add(residual_px);
  if (ch == vision::EpipolarChange::became_degraded)
    out.log.push_back(line(spdlog::level::warn, "model degraded: epipolar residual median " +
                                                    px(epipolar_.status().median_px) +
                                                    " (camera knocked out of alignment? recalibrate)"));
  else if (ch == vision::EpipolarChange::recovered)
    out.log.push_back(
        line(spdlog::level::info, "model healthy again: epipolar residual median " + px(epipolar_.status().median_px)));
}

// Calibration frames whose encoder samples have come: each takes the
// joints at its capture time from a line through the samples around it.
// A frame waits at most max_pending_s (final: no more waiting, at DONE).
void Cycle::drain_calibration_frames(double now_s, bool final, CycleOutput& out) {
  while (!pending_calib_.empty()) {
    const PendingCalibFrame& p = pending_calib_.front();
    const vision::EncoderAt q = encoders_.fitted_at(p.capture_time_s, cfg_.calibration.encoder_fit_samples);
    if (q.status == vision::EncoderLookup::too_new && !final &&
        now_s - p.capture_time_s < cfg_.calibration.max_pending_s)
      return;  // its samples are on their way
    if (q.ok() && session_->state() == S::collecting) {
      session_->add_frame(p.capture_time_s, q.joints, p.leds.left_px, p.leds.right_px);
    } else if (!q.ok()) {
      out.log.push_back(repeat("calibration frame", std::string("dropped, no encoder samples around its capture time: ") +
                                                        vision::to_string(q.status)));
    }
    pending_calib_.pop_front();
  }
}

void Cycle::process_frame(const FrameInput& f, double now_s, CycleOutput& out) {
  last_frame_s_ = now_s;
  last_left_ok_ = f.left_ok;
  last_right_ok_ = f.right_ok;
  if (f.image.width > 0) image_size_ = f.image;
  // A model is of the two cameras it was calibrated with (thesis 1.4): with
  // another pair its poses and lenses are someone else's.
  if (f.cameras.known()) seen_ = f.cameras;
  pair_changed_ = model_ && model_cameras_.known() && seen_.known() && !(seen_ == model_cameras_);
  overrun_ = f.processing_s > cfg_.health.processing_budget_s;
  if (overrun_)
    out.log.push_back(repeat("overrun", "frame processing took " + ms(f.processing_s) + ", over the budget of " +
                                            ms(cfg_.health.processing_budget_s)));
  FrameValues v;
  v.images_unpaired = f.images_unpaired;
  v.images_incomplete = f.images_incomplete;
  v.capture_time_s = f.capture_time_s;
  v.processing_s = f.processing_s;
  const vision::EncoderAt q = encoders_.at(f.capture_time_s);
  if (!q.ok())
    out.log.push_back(repeat("encoders", std::string("no joints at the capture time: ") + vision::to_string(q.status)));
  if (f.leds) {
    if (f.leds->ok) {
      if (model_) feed_epipolar(led_epipolar_px(*f.leds), out);
      // The frame waits for the encoder samples after it (drain_calibration_frames).
      if (session_->state() == S::collecting) pending_calib_.push_back({f.capture_time_s, *f.leds});
      if (reference_ && reference_->active()) feed_reference(*f.leds, q, out);
    } else {
      out.log.push_back(repeat("calibration frame", "LEDs not used: " + f.leds->why, spdlog::level::debug));
    }
  }
  if (f.marker && model_) feed_marker(*f.marker, out);
  if (f.pipe) {
    const PipeObservation& pipe = *f.pipe;
    if (std::isfinite(pipe.epipolar_residual_px)) feed_epipolar(pipe.epipolar_residual_px, out);
    v.contrast_dn = pipe.contrast_dn;
    v.exposure = pipe.exposure;
    v.measured_diameter_m = pipe.measured_diameter_m;
    if (pipe.found && pipe.diameter_m > 0.0) feed_diameter(pipe.diameter_m / pipe_diameter_m_, out);
    if (pipe.found && std::isfinite(pipe.taper_per_m)) feed_taper(pipe.taper_per_m, out);
    if (!pipe.found) {
      out.log.push_back(repeat("pipe", "not found: " + pipe.why, spdlog::level::debug));
    } else if (model_ && q.ok()) {
      vision::Vec2 xy = pipe.grab_point_m.head<2>();
      // Predicted to the time the PLC's motion controller acts on it.
      const double publish_s = now_s + cfg_.filter.lead_s;
      if (cfg_.filter.enabled) {
        filter_.update(f.capture_time_s, xy);
        if (auto e = filter_.predict(publish_s)) xy = e->position_m;
      }
      // The set-points put the real gripper on the grab point: with a
      // surveyed arm error, FK plus that error (thesis 6.2.2).
      v.ik = solve_setpoints(cfg_.robot, xy, model_notes_.arm_poly ? &*model_notes_.arm_poly : nullptr);
      v.have_result = true;
      v.grab_m = {xy.x(), xy.y(), gripper_height_m_};
      v.axis0 = pipe.axis_dir.normalized();
      v.quality = pipe.quality;
      v.stereo_points = pipe.stereo_points;
      v.fit_rms_m = pipe.fit_rms_m;
    }
  }
  last_ = v;
  out.frame = v;
}

void Cycle::publish(double t, bool new_frame, bool camera_configured, CycleOutput& out) {
  // camera-ok: a pair within camera_timeout_s; before the first pair, not ok.
  const bool cam_fresh = camera_configured && t - last_frame_s_ <= cfg_.camera.timeout_s;
  const bool left_ok = cam_fresh && last_left_ok_;
  const bool right_ok = cam_fresh && last_right_ok_;
  out.log.push_back(change("camera ok", left_ok && right_ok ? "yes"
                                        : left_ok           ? "left only"
                                        : right_ok          ? "right only"
                                                            : "no",
                           left_ok && right_ok ? spdlog::level::info : spdlog::level::warn));
  const bool enc_fresh = !encoders_.empty() && t - encoders_.newest().time_s <= cfg_.health.encoder_max_age_s;
  if (enc_fresh)
    out.log.push_back(change("encoder samples timed by the PLC clock (encoder_time)",
                             encoder_clock_.using_plc_time() ? "yes" : "no"));
  const bool link = handshake_.plc_link_ok(t);
  const auto state = session_->state();
  const bool calibrating = state == S::collecting || state == S::solving || reference_seq_.has_value();
  const bool degraded = this->degraded();
  const bool degraded_stops = degraded && cfg_.health.on_degraded == DegradedPolicy::stop;
  // Everything a result needs besides its own age (the handshake's rule).
  if (seen_.known()) {
    // The journal names both pairs (left / right) and which camera differs.
    std::string text = seen_.left + " / " + seen_.right;
    if (pair_changed_) {
      const bool l = seen_.left != model_cameras_.left, r = seen_.right != model_cameras_.right;
      text += ", not the calibrated " + model_cameras_.left + " / " + model_cameras_.right + " (" +
              (l && r ? "both cameras" : l ? "left camera" : "right camera") +
              " replaced): no results until recalibrated or CONFIRM_CAMERAS";
    } else if (model_ && !model_cameras_.known()) {
      text += " (the model file records no camera pair: not checked; CONFIRM_CAMERAS records this one)";
    }
    out.log.push_back(change("camera pair", text, pair_changed_ ? spdlog::level::warn : spdlog::level::info));
  }
  // A new pipe size: no results until the locator in use is of that size.
  const bool sized = !size_pending();
  out.log.push_back(change("pipe size", sized ? fmt::format("{:.1f} mm", pipe_diameter_m_ * 1e3)
                                              : fmt::format("{:.1f} mm asked for, the detector is being built for it "
                                                            "(no results until then; {:.1f} mm in use)",
                                                            requested_diameter_m_ * 1e3, pipe_diameter_m_ * 1e3)));
  const bool gates = !pair_changed_ && left_ok && right_ok && link && enc_fresh && model_.has_value() && !calibrating && !overrun_ &&
                     !degraded_stops && !internal_error_ && sized;
  if (new_frame) handshake_.on_result(gates && last_.have_result && last_.ik.ok(), last_.capture_time_s, t);

  FaultCode fault = FaultCode::none;
  if (!left_ok && !right_ok) fault = FaultCode::cameras_lost;
  else if (!left_ok) fault = FaultCode::camera_left_lost;
  else if (!right_ok) fault = FaultCode::camera_right_lost;
  else if (pair_changed_) fault = FaultCode::camera_pair_changed;
  else if (internal_error_) fault = FaultCode::internal_error;
  else if (model_file_error_) fault = FaultCode::model_file_error;
  else if (!link) fault = FaultCode::plc_link_lost;
  else if (!enc_fresh) fault = FaultCode::encoder_stale;
  else if (overrun_) fault = FaultCode::processing_overrun;
  else if (degraded) fault = FaultCode::model_degraded;
  else if (reference_fault_) fault = FaultCode::reference_refused;
  else if (state == S::failed) fault = FaultCode::calibration_failed;
  else if (!model_) fault = FaultCode::no_calibration;
  out.log.push_back(change("fault", std::to_string(static_cast<int>(fault)),
                           fault == FaultCode::none ? spdlog::level::info : spdlog::level::warn));

  StatusBits& s = out.status;
  s.online = true;
  s.results_valid = gates && handshake_.results_valid(t);
  s.plc_link_ok = link;
  s.camera_left_ok = left_ok;
  s.camera_right_ok = right_ok;
  s.calibrated = model_.has_value();
  // A bit that describes the result goes with results_valid.
  s.target_in_reach = s.results_valid && last_.have_result && last_.ik.ok();
  s.calibrating = calibrating;
  s.calibration_done = state == S::completed || state == S::accepted;
  s.calibration_failed = state == S::failed;
  s.model_degraded = degraded;
  s.fault = fault != FaultCode::none && fault != FaultCode::no_calibration;
  out.fault = fault;

  CalibrationValues& c = out.calibration;
  c.phase = phase_of(state);
  if (reference_seq_) c.phase = reference_job_ ? plc::CalibPhase::solving : plc::CalibPhase::collecting;
  c.samples = static_cast<double>(session_->progress().frames *
                                  static_cast<long>(session_->config().led_heights_m.size()));
  c.progress_percent = session_->progress().percent;
  const auto& outcome = session_->outcome();
  std::optional<vision::ModelFigures> fig =
      outcome ? outcome->headline() : (model_ ? std::optional(model_->figures) : std::nullopt);
  if (fig && fig->holdout_samples > 0) c.figures = fig;
  HealthValues& h = out.health;
  const auto median_of = [](const vision::DriftStatus& st) { return st.samples > 0 ? st.median : NAN; };
  h.marker_left = marker_left_.status().drifted;
  h.marker_right = marker_right_.status().drifted;
  h.pipe_diameter = diameter_.status().drifted;
  h.pipe_taper = taper_.status().drifted;
  h.scene = scene_.status().degraded;
  h.led_epipolar = epipolar_.status().degraded;
  h.marker_left_px = median_of(marker_left_.status());
  h.marker_right_px = median_of(marker_right_.status());
  h.diameter_error = median_of(diameter_.status()) - 1.0;
  h.taper_per_m = median_of(taper_.status());
  ModelValues& mv = out.model;
  mv.have_model = model_.has_value();
  if (model_) {
    mv.method = model_->method;
    mv.arm = model_notes_.arm_poly ? ModelValues::Arm::surveyed
             : model_->arm_sag     ? ModelValues::Arm::in_situ_sag
                                   : ModelValues::Arm::none;
    if (mv.arm != ModelValues::Arm::none) mv.arm_uncertainty_m = model_notes_.arm_uncertainty_m;
    if (model_notes_.arm_poly) mv.reference_accuracy_m = model_notes_.arm_poly->reference_mae_m;
  }
  if (reference_ran_) mv.reference_pose_recorded = reference_->last_recorded();
  // A proposal awaiting a decision that was corrected by a survey: its figure.
  if (state == S::completed && outcome && outcome->arm_poly) mv.reference_accuracy_m = outcome->arm_poly->reference_mae_m;
  out.pipe_diameter_m = pipe_diameter_m_;
  out.handshake = handshake_;
}

void write_registers(const CycleOutput& out, plc::InputUpdate& u) {
  out.handshake.write(u, out.now_s);
  const StatusBits& s = out.status;
  u.set_bit(names::status, names::bit_online, s.online);
  u.set_bit(names::status, names::bit_results_valid, s.results_valid);
  u.set_bit(names::status, names::bit_plc_link_ok, s.plc_link_ok);
  u.set_bit(names::status, names::bit_camera_left_ok, s.camera_left_ok);
  u.set_bit(names::status, names::bit_camera_right_ok, s.camera_right_ok);
  u.set_bit(names::status, names::bit_calibrated, s.calibrated);
  u.set_bit(names::status, names::bit_calibrating, s.calibrating);
  u.set_bit(names::status, names::bit_calibration_done, s.calibration_done);
  u.set_bit(names::status, names::bit_calibration_failed, s.calibration_failed);
  u.set_bit(names::status, names::bit_model_degraded, s.model_degraded);
  u.set_bit(names::status, names::bit_fault, s.fault);
  u.set(names::fault_code, static_cast<double>(out.fault));
  if (out.frame) {
    const FrameValues& v = *out.frame;
    if (v.have_result) {
      u.set(names::grab_x, v.grab_m.x());
      u.set(names::grab_y, v.grab_m.y());
      u.set(names::grab_z, v.grab_m.z());
      u.set(names::axis_x, v.axis0.x());
      u.set(names::axis_y, v.axis0.y());
      u.set(names::axis_z, v.axis0.z());
      u.set(names::detection_quality, v.quality);
      u.set(names::stereo_points, v.stereo_points);
      u.set(names::axis_fit_rms, v.fit_rms_m);
    } else {
      for (auto n : {names::grab_x, names::grab_y, names::grab_z, names::axis_x, names::axis_y, names::axis_z,
                     names::detection_quality, names::axis_fit_rms})
        u.set_invalid(n);
      u.set(names::stereo_points, 0);
    }
    // The same code path as link-test: IK set-points (target_in_reach is set below).
    write_setpoints(u, v.have_result ? &v.ik : nullptr);
    u.set(names::capture_time, v.capture_time_s);
    u.set(names::processing_latency, v.processing_s);
    // Optional in the map (absent: nothing written); u16 counters that wrap.
    if (v.images_unpaired) u.set(names::camera_images_unpaired, static_cast<double>(*v.images_unpaired % 65536));
    if (v.images_incomplete)
      u.set(names::camera_images_incomplete, static_cast<double>(*v.images_incomplete % 65536));
    // Image quality (optional in the map): a frame without a pipe task, or
    // whose images could not be read, leaves them invalid.
    u.set(names::band_contrast, v.contrast_dn >= 0.0f ? static_cast<double>(v.contrast_dn) : NAN);
    if (v.exposure) {
      u.set(names::exposure_left, static_cast<double>((*v.exposure)[0]));
      u.set(names::exposure_right, static_cast<double>((*v.exposure)[1]));
    } else {
      u.set_invalid(names::exposure_left);
      u.set_invalid(names::exposure_right);
    }
    u.set(names::pipe_diameter_measured, v.measured_diameter_m);  // NaN: the invalid code
  }
  if (out.pipe_diameter_m > 0.0) u.set(names::pipe_diameter_active, out.pipe_diameter_m);
  u.set_bit(names::status, names::bit_target_in_reach, s.target_in_reach);
  const CalibrationValues& c = out.calibration;
  u.set(names::calib_phase, static_cast<double>(c.phase));
  u.set(names::calib_samples, c.samples);
  u.set(names::calib_progress, c.progress_percent);
  if (c.figures) {
    u.set(names::accuracy_points, static_cast<double>(c.figures->holdout_samples));
    u.set(names::accuracy_mae, c.figures->mae_ed_m);
    u.set(names::accuracy_max, c.figures->max_ed_m);
    u.set(names::accuracy_rms, rms_ed_m(*c.figures));
  }
  const HealthValues& h = out.health;
  u.set_bit(names::degraded_cues, names::bit_cue_marker_left, h.marker_left);
  u.set_bit(names::degraded_cues, names::bit_cue_marker_right, h.marker_right);
  u.set_bit(names::degraded_cues, names::bit_cue_pipe_diameter, h.pipe_diameter);
  u.set_bit(names::degraded_cues, names::bit_cue_pipe_taper, h.pipe_taper);
  u.set_bit(names::degraded_cues, names::bit_cue_scene, h.scene);
  u.set_bit(names::degraded_cues, names::bit_cue_led_epipolar, h.led_epipolar);
  u.set(names::marker_offset_left, h.marker_left_px);  // NaN: the invalid code
  u.set(names::marker_offset_right, h.marker_right_px);
  u.set(names::pipe_diameter_error, h.diameter_error);
  u.set(names::pipe_taper, h.taper_per_m);
  const ModelValues& mv = out.model;
  // enum CameraModel: 0 none, 1 DLT, 2 SDLT, 3 refined (an affine model is never served).
  double cam = 0.0;
  if (mv.have_model) {
    cam = mv.method == vision::ModelMethod::dlt    ? 1.0
          : mv.method == vision::ModelMethod::sdlt ? 2.0
                                                   : 3.0;
  }
  u.set(names::camera_model, cam);
  u.set(names::arm_model, static_cast<double>(mv.arm));
  u.set(names::arm_model_uncertainty, mv.arm_uncertainty_m);
  u.set(names::reference_accuracy, mv.reference_accuracy_m);
  u.set(names::reference_pose_recorded, mv.reference_pose_recorded);
}

}  // namespace tdh::service
