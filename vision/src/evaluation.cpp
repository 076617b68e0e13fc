#include "tdh/vision/evaluation.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::vision {

std::vector<ReprojectionResidual> reproject_samples(const StereoModel& model,
                                                    std::span<const CalibrationSample> samples) {
  std::vector<ReprojectionResidual> out(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Vec3 p1 = base_to_torso(samples[i].theta1_rad, reference_position(samples[i], model.arm_sag));
    const auto pred = project_model(model, p1);
    if (!pred) continue;
    auto& r = out[i];
    r.valid = true;
    r.left_predicted_px = pred->first;
    r.right_predicted_px = pred->second;
    r.left_residual_px = samples[i].left_px - pred->first;
    r.right_residual_px = samples[i].right_px - pred->second;
  }
  return out;
}

std::vector<PositionError> triangulate_samples(const StereoModel& model, std::span<const CalibrationSample> samples) {
  std::vector<PositionError> out(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Triangulation t = triangulate(model, samples[i].left_px, samples[i].right_px);
    auto& e = out[i];
    e.status = t.status;
    if (!t.ok()) continue;
    // eq. 4-1: the torso angle at capture maps the point to {0}.
    e.estimate_p0 = torso_to_base(samples[i].theta1_rad, t.p1);
    e.error_m = e.estimate_p0 - reference_position(samples[i], model.arm_sag);
    e.ed_m = e.error_m.norm();
  }
  return out;
}

AccuracyFigures summarize(std::span<const PositionError> errors, std::span<const ReprojectionResidual> residuals) {
  AccuracyFigures f;
  double sum_ed = 0.0, sum_ed2 = 0.0;
  Vec3 sum_abs = Vec3::Zero();
  for (const auto& e : errors) {
    if (!e.ok()) {
      ++f.failed;
      continue;
    }
    ++f.n;
    const Vec3 a = e.error_m.cwiseAbs();
    sum_abs += a;
    sum_ed += e.ed_m;
    sum_ed2 += e.ed_m * e.ed_m;
    f.max_x_m = std::max(f.max_x_m, a.x());
    f.max_y_m = std::max(f.max_y_m, a.y());
    f.max_z_m = std::max(f.max_z_m, a.z());
    f.max_ed_m = std::max(f.max_ed_m, e.ed_m);
  }
  if (f.n > 0) {
    const double n = static_cast<double>(f.n);
    f.mae_x_m = sum_abs.x() / n;
    f.mae_y_m = sum_abs.y() / n;
    f.mae_z_m = sum_abs.z() / n;
    f.mae_ed_m = sum_ed / n;
    f.std_ed_m = std::sqrt(std::max(sum_ed2 / n - f.mae_ed_m * f.mae_ed_m, 0.0));
  }
  double sum_r2 = 0.0;
  long points = 0;
  for (const auto& r : residuals) {
    if (!r.valid) continue;
    sum_r2 += r.left_residual_px.squaredNorm() + r.right_residual_px.squaredNorm();
    points += 2;
  }
  f.rms_reproj_px = points > 0 ? std::sqrt(sum_r2 / static_cast<double>(points)) : 0.0;
  return f;
}

AccuracyFigures evaluate(const StereoModel& model, std::span<const CalibrationSample> samples) {
  const auto e = triangulate_samples(model, samples);
  const auto r = reproject_samples(model, samples);
  return summarize(e, r);
}

}  // namespace tdh::vision
