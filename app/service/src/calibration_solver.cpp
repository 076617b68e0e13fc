#include "tdh/service/calibration_solver.hpp"

#include "tdh/vision/evaluation.hpp"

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

StereoCalibrationSolver::StereoCalibrationSolver(vision::ImageSize image, vision::RefineOptions refine)
    : image_(image), refine_(refine) {}

void StereoCalibrationSolver::add(const vision::CalibrationPoint& p) { acc_.add(to_sample(p)); }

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
  vision::CalibrationOutcome out;
  std::vector<vision::CalibrationSample> fit_s, hold_s;
  fit_s.reserve(fit.size());
  hold_s.reserve(holdout.size());
  for (const auto& p : fit) fit_s.push_back(to_sample(p));
  for (const auto& p : holdout) hold_s.push_back(to_sample(p));

  std::optional<vision::StereoModel> dlt_model, sdlt_model, refined_model;
  std::string why;
  long dropped = 0, refined_dropped = 0;
  std::vector<vision::HeldOutError> dlt_points, sdlt_points, refined_points;
  const vision::CalibrationResult dlt = vision::solve_dlt(acc_, image_);
  if (dlt.ok()) {
    dlt_model = dlt.model;
    out.dlt = test_model(*dlt_model, fit_s, hold_s, &dropped, &dlt_points);
    dlt_model->figures = *out.dlt;
  } else {
    why += "DLT: " + dlt.reason + "; ";
  }
  const vision::CalibrationResult sdlt = vision::solve_sdlt(acc_, image_);
  if (sdlt.ok()) {
    sdlt_model = sdlt.model;
    out.sdlt = test_model(*sdlt_model, fit_s, hold_s, &dropped, &sdlt_points);
    sdlt_model->figures = *out.sdlt;
  } else {
    why += "SDLT: " + sdlt.reason + "; ";
  }
  const vision::RefineResult ref =
      dlt_model ? vision::refine_stereo(*dlt_model, fit_s, refine_) : vision::refine_stereo(fit_s, image_, refine_);
  if (ref.ok()) {
    refined_model = ref.model;
    out.refined = test_model(*refined_model, fit_s, hold_s, &dropped, &refined_points);
    refined_dropped = dropped;
    refined_model->figures = *out.refined;
  } else {
    why += "refined: " + ref.reason + "; ";
  }

  if (refined_model) {
    out.model = refined_model;
    out.holdout_errors = std::move(refined_points);
  } else {
    double best = std::numeric_limits<double>::infinity();
    if (dlt_model && out.dlt->mae_ed_m < best) {
      best = out.dlt->mae_ed_m;
      out.model = dlt_model;
      out.holdout_errors = dlt_points;
    }
    if (sdlt_model && out.sdlt->mae_ed_m < best) {
      out.model = sdlt_model;
      out.holdout_errors = std::move(sdlt_points);
    }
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
  if (out.model && refined_model && refined_dropped > 0) {
    out.message += (out.message.empty() ? "" : " ") + std::to_string(refined_dropped) +
                   " held-out points beyond the median + 6 robust sigmas left out of the accuracy test";
  }
  return out;
}

}  // namespace tdh::service
