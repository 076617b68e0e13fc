#include "tdh/service/calibration_solver.hpp"

#include "tdh/vision/evaluation.hpp"

#include <cmath>
#include <limits>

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

StereoCalibrationSolver::StereoCalibrationSolver(vision::ImageSize image, vision::RefineOptions refine)
    : image_(image), refine_(refine) {}

void StereoCalibrationSolver::add(const vision::CalibrationPoint& p) { acc_.add(to_sample(p)); }

namespace {

// Fills the accuracy-test part of the figures from the held-out samples.
vision::ModelFigures test_model(const vision::StereoModel& model, std::span<const vision::CalibrationSample> fit,
                                std::span<const vision::CalibrationSample> holdout) {
  vision::ModelFigures f = model.figures;
  if (f.samples == 0) {
    f.samples = static_cast<long>(fit.size());
    f.rms_reproj_px = vision::evaluate(model, fit).rms_reproj_px;
  }
  const vision::AccuracyFigures a = vision::evaluate(model, holdout);
  f.holdout_samples = a.n;
  f.mae_ed_m = a.mae_ed_m;
  f.std_ed_m = a.std_ed_m;
  f.max_ed_m = a.max_ed_m;
  return f;
}

}  // namespace

vision::CalibrationOutcome StereoCalibrationSolver::solve(const std::vector<vision::CalibrationPoint>& fit,
                                                          const std::vector<vision::CalibrationPoint>& holdout) {
  vision::CalibrationOutcome out;
  std::vector<vision::CalibrationSample> fit_s, hold_s;
  fit_s.reserve(fit.size());
  hold_s.reserve(holdout.size());
  for (const auto& p : fit) fit_s.push_back(to_sample(p));
  for (const auto& p : holdout) hold_s.push_back(to_sample(p));

  std::optional<vision::StereoModel> dlt_model, sdlt_model, refined_model;
  std::string why;
  const vision::CalibrationResult dlt = vision::solve_dlt(acc_, image_);
  if (dlt.ok()) {
    dlt_model = dlt.model;
    out.dlt = test_model(*dlt_model, fit_s, hold_s);
    dlt_model->figures = *out.dlt;
  } else {
    why += "DLT: " + dlt.reason + "; ";
  }
  const vision::CalibrationResult sdlt = vision::solve_sdlt(acc_, image_);
  if (sdlt.ok()) {
    sdlt_model = sdlt.model;
    out.sdlt = test_model(*sdlt_model, fit_s, hold_s);
    sdlt_model->figures = *out.sdlt;
  } else {
    why += "SDLT: " + sdlt.reason + "; ";
  }
  const vision::RefineResult ref =
      dlt_model ? vision::refine_stereo(*dlt_model, fit_s, refine_) : vision::refine_stereo(fit_s, image_, refine_);
  if (ref.ok()) {
    refined_model = ref.model;
    out.refined = test_model(*refined_model, fit_s, hold_s);
    refined_model->figures = *out.refined;
  } else {
    why += "refined: " + ref.reason + "; ";
  }

  if (refined_model) {
    out.model = refined_model;
  } else {
    double best = std::numeric_limits<double>::infinity();
    if (dlt_model && out.dlt->mae_ed_m < best) {
      best = out.dlt->mae_ed_m;
      out.model = dlt_model;
    }
    if (sdlt_model && out.sdlt->mae_ed_m < best) out.model = sdlt_model;
  }
  if (!out.model) {
    out.failure = vision::CalibrationFailure::solver_failed;
    out.message = why.empty() ? "no model solved" : why;
  } else if (out.model->figures.holdout_samples == 0) {
    out.failure = vision::CalibrationFailure::solver_failed;
    out.message = "no held-out sample could be triangulated with the new model";
  } else if (!why.empty()) {
    out.message = why;  // a secondary model failed; the chosen one is fine
  }
  return out;
}

}  // namespace tdh::service
