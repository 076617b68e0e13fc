#include "tdh/service/calibration_solver.hpp"

#include "tdh/vision/evaluation.hpp"
#include "tdh/vision/model_choice.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace tdh::service {

vision::CalibrationSample to_sample(const vision::CalibrationPoint& p) {
  vision::CalibrationSample s;
  s.p0 = p.base_m;
  s.theta1_rad = p.joints.theta1_rad;
  s.left_px = p.left_px;
  s.right_px = p.right_px;
  s.d2_m = p.joints.d2_m;
  return s;
}

double rms_ed_m(const vision::ModelFigures& f) { return std::sqrt(f.mae_ed_m * f.mae_ed_m + f.std_ed_m * f.std_ed_m); }

StereoCalibrationSolver::StereoCalibrationSolver(vision::ImageSize image, vision::RefineOptions refine,
                                                 std::optional<SurveyedReference> reference)
    : image_(image), refine_(refine), reference_(std::move(reference)) {}

void StereoCalibrationSolver::add(const vision::CalibrationPoint&) {}

namespace {

// Fills the accuracy-test part of the figures from the held-out samples.
// The test is robust like the fit: a held-out point whose error lies beyond
// the median plus 6 robust sigmas (1.4826 MAD) is a failed measurement (a
// wrong LED detection, a frame paired with the wrong encoder time), not the
// model's error; it is left out of the figures and counted in `dropped`.
vision::ModelFigures test_model(const vision::StereoModel& model, std::span<const vision::CalibrationSample> fit,
                                std::span<const vision::CalibrationSample> holdout, long* dropped,
                                std::vector<vision::HeldOutError>* points) {
  vision::ModelFigures f = model.figures;
  if (f.samples == 0) {
    f.samples = static_cast<long>(fit.size());
    f.rms_reproj_px = vision::evaluate(model, fit).rms_reproj_px;
  }
  const auto errors = vision::triangulate_samples(model, holdout);
  const auto residuals = vision::reproject_samples(model, holdout);
  std::vector<double> ed;
  for (const auto& e : errors) {
    if (e.ok()) ed.push_back(e.ed_m);
  }
  double limit = std::numeric_limits<double>::infinity();
  if (ed.size() >= 20) {
    auto median_of = [](std::vector<double> v) {
      const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
      std::nth_element(v.begin(), mid, v.end());
      return *mid;
    };
    const double med = median_of(ed);
    for (double& x : ed) x = std::abs(x - med);
    limit = med + 6.0 * 1.4826 * median_of(ed);
  }
  std::vector<vision::PositionError> kept_e;
  std::vector<vision::ReprojectionResidual> kept_r;
  *dropped = 0;
  points->clear();
  for (std::size_t i = 0; i < errors.size(); ++i) {
    const bool left_out = errors[i].ok() && errors[i].ed_m > limit;
    if (errors[i].ok())
      points->push_back({vision::reference_position(holdout[i], model.arm_sag), errors[i].error_m, errors[i].ed_m, left_out});
    if (left_out) {
      ++*dropped;
      continue;
    }
    kept_e.push_back(errors[i]);
    kept_r.push_back(residuals[i]);
  }
  const vision::AccuracyFigures a = vision::summarize(kept_e, kept_r);
  f.holdout_samples = a.n;
  f.mae_ed_m = a.mae_ed_m;
  f.std_ed_m = a.std_ed_m;
  f.max_ed_m = a.max_ed_m;
  return f;
}

}  // namespace

vision::CalibrationOutcome StereoCalibrationSolver::solve(const std::vector<vision::CalibrationPoint>& fit,
                                                          const std::vector<vision::CalibrationPoint>& holdout) {
  using vision::CandidateKind;
  vision::CalibrationOutcome out;
  std::vector<vision::CalibrationSample> fit_s, hold_s;
  fit_s.reserve(fit.size());
  hold_s.reserve(holdout.size());
  // In sweep order: the choice's blocks are contiguous stretches of it.
  for (const auto& p : fit) fit_s.push_back(to_sample(p));
  for (const auto& p : holdout) hold_s.push_back(to_sample(p));
  vision::ChoiceOptions co;
  co.refine = refine_;
  co.try_arm_term = refine_.estimate_arm_sag;
  if (reference_) {
    // The surveyed arm error in place of the in-situ guess (thesis 6.2.2).
    fit_s = vision::apply_arm_correction(fit_s, reference_->poly);
    hold_s = vision::apply_arm_correction(hold_s, reference_->poly);
    co.try_arm_term = false;
  }
  vision::ModelChoice choice = vision::choose_model(fit_s, image_, co);
  if (!choice.ok) {
    out.failure = vision::CalibrationFailure::solver_failed;
    out.message = choice.reason.empty() ? "no model solved" : choice.reason;
    return out;
  }

  // The accuracy test of every candidate that solved, on the held-out frames.
  std::optional<vision::ModelFigures> figs[vision::kCandidateKinds];
  std::vector<vision::HeldOutError> points[vision::kCandidateKinds];
  long dropped[vision::kCandidateKinds] = {};
  for (int k = 0; k < vision::kCandidateKinds; ++k) {
    const auto& ev = choice.candidates[static_cast<std::size_t>(k)];
    if (!ev.solved) continue;
    auto& m = choice.models[static_cast<std::size_t>(k)];
    figs[k] = test_model(m, fit_s, hold_s, &dropped[k], &points[k]);
    m.figures = *figs[k];
  }
  const int chosen = static_cast<int>(choice.chosen);
  const int ra = static_cast<int>(CandidateKind::refined_arm), rf = static_cast<int>(CandidateKind::refined);
  out.dlt = figs[static_cast<int>(CandidateKind::dlt)];
  out.sdlt = figs[static_cast<int>(CandidateKind::sdlt)];
  // The refined figures are those of the refined variant proposed (or, when
  // a linear model was, of the one with the arm term when it was measured).
  out.refined = chosen == ra || chosen == rf ? figs[chosen] : (figs[ra] ? figs[ra] : figs[rf]);
  vision::StereoModel model = choice.models[static_cast<std::size_t>(chosen)];
  model.image = image_;
  out.holdout_errors = std::move(points[chosen]);
  out.choice = std::string(vision::to_string(choice.chosen)) + (reference_ ? "+reference" : "");
  out.choice_reason = choice.why;
  if (model.arm_sag) {
    // The term's jackknife standard error over the blocks, at the sweep's
    // full retraction.
    double d2_min = model.arm_sag->reference_d2_m;
    for (const auto& s : fit_s) d2_min = std::min(d2_min, s.d2_m);
    out.arm_uncertainty_m =
        choice.candidates[static_cast<std::size_t>(ra)].arm_jackknife_per_m * (model.arm_sag->reference_d2_m - d2_min);
  }
  if (model.figures.holdout_samples == 0) {
    out.failure = vision::CalibrationFailure::solver_failed;
    out.message = "no held-out sample could be triangulated with the new model";
    return out;
  }
  if (reference_) {
    vision::ArmPolynomial poly = reference_->poly;
    vision::ReferenceBound bound;
    bound.floor_m = reference_->bound_m;
    const vision::ReferenceAccuracy acc = vision::reference_accuracy(model, reference_->points, bound);
    poly.reference_mae_m = acc.mae_m;
    poly.reference_max_m = acc.max_m;
    if (acc.n == 0 || acc.refused) {
      out.failure = vision::CalibrationFailure::reference_refused;
      out.message = acc.n == 0 ? "no reference point could be triangulated with the corrected model"
                               : fmt::format("the survey disagrees with the images by {:.1f} mm at the survey "
                                             "file's line {} (bound {:.1f} mm: {:g} times the {:.1f} mm the "
                                             "images and the survey explain there, at least {:.1f} mm): a "
                                             "mistyped or mismeasured coordinate; reference refused",
                                             acc.refused_error_m * 1e3, acc.refused_line,
                                             acc.refused_allowance_m * 1e3, acc.refused_sigmas, acc.refused_sigma_m * 1e3,
                                             bound.floor_m * 1e3);
      out.arm_poly = poly;
      return out;
    }
    out.arm_poly = poly;
    out.arm_uncertainty_m = reference_->lopo_rms_m;
    // The reference points and the FK hold-out measure the same model: the
    // reference points clearly worse than the hold-out and the survey's
    // noise explain mean the arm's error is not what the polynomial says.
    const double hold_rms = rms_ed_m(model.figures);
    if (acc.rms_m > 2.0 * std::hypot(hold_rms, reference_->lopo_rms_m)) {
      out.message = fmt::format("reference points RMS {:.2f} mm against {:.2f} mm on the FK hold-out: the arm "
                                "error is not modelled by the polynomial",
                                acc.rms_m * 1e3, hold_rms * 1e3);
    }
  }
  if (dropped[chosen] > 0) {
    out.message += (out.message.empty() ? "" : "; ") + std::to_string(dropped[chosen]) +
                   " held-out points beyond the median + 6 robust sigmas left out of the accuracy test";
  }
  out.model = std::move(model);
  return out;
}

}  // namespace tdh::service
