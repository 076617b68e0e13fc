#pragma once
// Model evaluation both ways (thesis Tables 3-1 and 3-2):
//   model + 3-D points -> predicted pixels and reprojection residuals;
//   model + pixels     -> triangulated points in {0} (torso_to_base with the
//                         sample's theta1, eq. 4-1) and their errors.
// The summary carries the figures of the thesis' Tables 5-3 to 5-6.
// The known position of a sample is reference_position(): for a refined model
// solved with an arm-sag estimate and a sample that carries d2 (a held-out
// sweep sample), FK lowered by that sag; a validation target's position is
// used as it is.
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/stereo_model.hpp"
#include "tdh/vision/triangulation.hpp"

#include <span>
#include <vector>

namespace tdh::vision {

struct ReprojectionResidual {
  bool valid = false;             // false when the point is behind a camera
  Vec2 left_predicted_px = Vec2::Zero();
  Vec2 right_predicted_px = Vec2::Zero();
  Vec2 left_residual_px = Vec2::Zero();   // observed - predicted
  Vec2 right_residual_px = Vec2::Zero();
};

struct PositionError {
  TriangulationStatus status = TriangulationStatus::invalid_input;
  Vec3 estimate_p0 = Vec3::Zero();  // triangulated point in {0}
  Vec3 error_m = Vec3::Zero();      // estimate - known position
  double ed_m = 0.0;                // Euclidean distance
  bool ok() const { return status == TriangulationStatus::ok; }
};

// Table 3-1/3-2 evaluation row: p1 from the sample, predicted observed pixels.
std::vector<ReprojectionResidual> reproject_samples(const StereoModel& model,
                                                    std::span<const CalibrationSample> samples);
// Table 3-1/3-2 3-D estimation row.
std::vector<PositionError> triangulate_samples(const StereoModel& model, std::span<const CalibrationSample> samples);

// The names are the JSON keys of `tdh-calib eval --json`.
struct AccuracyFigures {
  long n = 0;            // samples with a valid triangulation
  long failed = 0;       // samples that could not be triangulated (behind a camera, degenerate)
  double mae_x_m = 0.0, mae_y_m = 0.0, mae_z_m = 0.0;  // mean |error| per axis of {0}
  double mae_ed_m = 0.0; // mean Euclidean distance
  double std_ed_m = 0.0; // its (population) standard deviation
  double max_x_m = 0.0, max_y_m = 0.0, max_z_m = 0.0, max_ed_m = 0.0;
  double rms_reproj_px = 0.0;  // RMS of the 2-D reprojection residual over both images
};

AccuracyFigures summarize(std::span<const PositionError> errors, std::span<const ReprojectionResidual> residuals);
// Both directions at once.
AccuracyFigures evaluate(const StereoModel& model, std::span<const CalibrationSample> samples);

}  // namespace tdh::vision
