#include "tdh/vision/calibration_session.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

namespace tdh::vision {

const char* to_string(CalibrationFailure f) {
  switch (f) {
    case CalibrationFailure::none: return "none";
    case CalibrationFailure::too_few_samples: return "too few samples";
    case CalibrationFailure::solver_failed: return "solver failed";
    case CalibrationFailure::accuracy: return "accuracy test failed";
    case CalibrationFailure::aborted: return "aborted";
    case CalibrationFailure::reference_refused: return "reference refused";
  }
  return "unknown";
}

const char* to_string(CalibrationState s) {
  switch (s) {
    case CalibrationState::idle: return "idle";
    case CalibrationState::collecting: return "collecting";
    case CalibrationState::solving: return "solving";
    case CalibrationState::completed: return "completed";
    case CalibrationState::failed: return "failed";
    case CalibrationState::accepted: return "accepted";
    case CalibrationState::rejected: return "rejected";
    case CalibrationState::aborted: return "aborted";
  }
  return "unknown";
}

std::optional<ModelFigures> CalibrationOutcome::headline() const {
  if (model) {
    switch (model->method) {
      case ModelMethod::refined: if (refined) return refined; break;
      case ModelMethod::sdlt: if (sdlt) return sdlt; break;
      case ModelMethod::dlt: if (dlt) return dlt; break;
      case ModelMethod::affine: break;  // the in-situ session solves no affine model
    }
  }
  if (refined) return refined;
  if (sdlt) return sdlt;
  return dlt;
}

CalibrationSession::CalibrationSession(CalibrationSessionConfig cfg, CalibrationSolverFactory factory)
    : cfg_(std::move(cfg)), factory_(std::move(factory)) {
  cfg_.holdout_fraction = std::clamp(cfg_.holdout_fraction, 0.0, 0.9);
  cfg_.target_frames = std::max(1L, cfg_.target_frames);
  // Heights in descending order: the first detection from the top of the image is the highest LED.
  order_.resize(cfg_.led_heights_m.size());
  std::iota(order_.begin(), order_.end(), 0);
  std::sort(order_.begin(), order_.end(),
            [this](std::size_t a, std::size_t b) { return cfg_.led_heights_m[a] > cfg_.led_heights_m[b]; });
}

CommandResult CalibrationSession::start() {
  if (state_ == CalibrationState::collecting || state_ == CalibrationState::solving)
    return CommandResult::wrong_state;
  // A pending result is discarded by a new START, as by REJECT.
  solver_ = factory_();
  samples_.clear();
  samples_.reserve(static_cast<std::size_t>(std::min(cfg_.target_frames, cfg_.max_frames)) *
                   cfg_.led_heights_m.size());
  progress_ = {};
  outcome_.reset();
  job_taken_ = false;
  ++job_id_;
  state_ = CalibrationState::collecting;
  return CommandResult::ok;
}

CommandResult CalibrationSession::done() {
  if (state_ != CalibrationState::collecting) return CommandResult::wrong_state;
  if (progress_.fit_frames < cfg_.min_fit_frames || progress_.holdout_frames < 1) {
    CalibrationOutcome o;
    o.failure = CalibrationFailure::too_few_samples;
    o.message = std::to_string(progress_.fit_frames) + " fit frames, " + std::to_string(progress_.holdout_frames) +
                " held out; at least " + std::to_string(cfg_.min_fit_frames) + " fit frames needed";
    outcome_ = std::move(o);
    state_ = CalibrationState::failed;
    return CommandResult::ok;
  }
  state_ = CalibrationState::solving;
  job_taken_ = false;
  return CommandResult::ok;
}

CommandResult CalibrationSession::accept() {
  if (state_ != CalibrationState::completed) return CommandResult::wrong_state;
  state_ = CalibrationState::accepted;
  return CommandResult::ok;
}

CommandResult CalibrationSession::reject() {
  if (state_ != CalibrationState::completed && state_ != CalibrationState::failed) return CommandResult::wrong_state;
  state_ = CalibrationState::rejected;
  return CommandResult::ok;
}

CommandResult CalibrationSession::abort() {
  if (state_ == CalibrationState::collecting || state_ == CalibrationState::solving) {
    CalibrationOutcome o;
    o.failure = CalibrationFailure::aborted;
    o.message = std::string("aborted while ") + to_string(state_);
    outcome_ = std::move(o);
  }
  ++job_id_;  // a running solve becomes stale
  solver_.reset();
  state_ = CalibrationState::aborted;
  return CommandResult::ok;
}

FrameVerdict CalibrationSession::add_frame(double capture_time_s, const Joints& q, std::span<const Vec2> left_px,
                                           std::span<const Vec2> right_px) {
  if (state_ != CalibrationState::collecting) return FrameVerdict::not_collecting;
  const std::size_t n = cfg_.led_heights_m.size();
  if (left_px.size() != n || right_px.size() != n) {
    ++progress_.rejected_frames;
    return FrameVerdict::wrong_led_count;
  }
  if (!std::isfinite(q.theta1_rad) || !std::isfinite(q.d2_m) || !std::isfinite(q.theta3_rad))
    return FrameVerdict::bad_joints;
  if (progress_.frames >= cfg_.max_frames) return FrameVerdict::full;

  std::array<Vec2, 16> l{}, r{};
  if (n > l.size()) return FrameVerdict::wrong_led_count;
  std::copy(left_px.begin(), left_px.end(), l.begin());
  std::copy(right_px.begin(), right_px.end(), r.begin());
  auto by_y = [](const Vec2& a, const Vec2& b) { return a.y() < b.y(); };
  std::sort(l.begin(), l.begin() + static_cast<std::ptrdiff_t>(n), by_y);
  std::sort(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(n), by_y);

  // Interleaved hold-out: frame i is held out when floor((i+1) f) > floor(i f).
  const long i = progress_.frames;
  const bool holdout = std::floor((i + 1) * cfg_.holdout_fraction) > std::floor(i * cfg_.holdout_fraction);
  const Vec3 grip0 = forward(cfg_.geometry, q);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t led = order_[k];
    CalibrationPoint p;
    p.base_m = grip0 + Vec3(0.0, 0.0, cfg_.led_heights_m[led]);
    p.torso_m = base_to_torso(q.theta1_rad, p.base_m);
    p.left_px = l[k];
    p.right_px = r[k];
    p.joints = q;
    p.time_s = capture_time_s;
    p.frame = static_cast<std::uint32_t>(i);
    p.led = static_cast<int>(led);
    p.holdout = holdout;
    if (!holdout) solver_->add(p);
    samples_.push_back(p);
  }
  ++progress_.frames;
  if (holdout)
    ++progress_.holdout_frames;
  else
    ++progress_.fit_frames;
  progress_.percent = static_cast<int>(std::min(100L, progress_.frames * 100 / cfg_.target_frames));
  return FrameVerdict::used;
}

std::optional<SolveJob> CalibrationSession::take_job() {
  if (state_ != CalibrationState::solving || job_taken_) return std::nullopt;
  job_taken_ = true;
  auto fit = std::make_shared<std::vector<CalibrationPoint>>();
  auto hold = std::make_shared<std::vector<CalibrationPoint>>();
  fit->reserve(static_cast<std::size_t>(progress_.fit_frames) * cfg_.led_heights_m.size());
  hold->reserve(static_cast<std::size_t>(progress_.holdout_frames) * cfg_.led_heights_m.size());
  for (const auto& p : samples_) (p.holdout ? hold : fit)->push_back(p);
  return SolveJob{job_id_, solver_, std::move(fit), std::move(hold)};
}

void CalibrationSession::finish(std::uint64_t job_id, CalibrationOutcome outcome) {
  if (state_ != CalibrationState::solving || job_id != job_id_) return;
  if (outcome.failure == CalibrationFailure::none && !outcome.model) {
    outcome.failure = CalibrationFailure::solver_failed;
    if (outcome.message.empty()) outcome.message = "the solver returned no model";
  }
  if (outcome.failure == CalibrationFailure::none) {
    const auto fig = outcome.headline();
    if (fig && fig->mae_ed_m > cfg_.max_mae_m) {
      outcome.failure = CalibrationFailure::accuracy;
      outcome.message = "accuracy test: mean error " + std::to_string(fig->mae_ed_m * 1000.0) + " mm > " +
                        std::to_string(cfg_.max_mae_m * 1000.0) + " mm";
    }
  }
  state_ = outcome.failure == CalibrationFailure::none ? CalibrationState::completed : CalibrationState::failed;
  outcome_ = std::move(outcome);
}

CommandResult CalibrationSession::propose(CalibrationOutcome outcome) {
  if (state_ != CalibrationState::completed && state_ != CalibrationState::accepted &&
      state_ != CalibrationState::rejected)
    return CommandResult::wrong_state;
  if (!outcome.ok()) return CommandResult::wrong_state;
  outcome_ = std::move(outcome);
  state_ = CalibrationState::completed;
  return CommandResult::ok;
}

const StereoModel* CalibrationSession::pending_model() const {
  if (state_ != CalibrationState::completed || !outcome_ || !outcome_->model) return nullptr;
  return &*outcome_->model;
}

}  // namespace tdh::vision
