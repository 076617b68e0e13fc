#pragma once
// The in-situ calibration's solver (vision::CalibrationSolver) on top of the
// calibration code. At DONE every candidate (DLT, SDLT, the refined model
// with and without the arm term) is fitted to the fit samples in sweep order
// and the one the evidence favours is proposed (vision::choose_model: held
// out by contiguous blocks of the sweep, the arm term set aside when the
// cameras could mimic it or when it follows the blocks; the same choice as
// `tdh-calib solve --method auto`). Every candidate that solved is then run
// through the accuracy test on the held-out samples (thesis 6.2.1), and the
// outcome carries the choice, its reason and the arm model's uncertainty.
//
// With surveyed reference points (CALIB_REFERENCE) the sweep's positions,
// fit and held out, are first corrected by the arm-error polynomial fitted
// to them (thesis 6.2.2), the arm term is not tried, and the proposal is
// refused when its triangulation of the reference points disagrees with the
// survey by more than the stated bound (a mistyped coordinate).
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/refine.hpp"

#include <memory>
#include <optional>
#include <vector>

namespace tdh::service {

struct SurveyedReference {
  vision::ArmPolynomial poly;                  // fitted to `points` (fit_arm_polynomial)
  std::vector<vision::ReferencePoint> points;  // the recorded poses with their survey
  double lopo_rms_m = 0.0;                     // the polynomial's leave-one-pose-out prediction RMS
  double bound_m = 0.010;                      // largest disagreement of a point's survey with its images
};

class StereoCalibrationSolver : public vision::CalibrationSolver {
 public:
  StereoCalibrationSolver(vision::ImageSize image, vision::RefineOptions refine = {},
                          std::optional<SurveyedReference> reference = std::nullopt);
  // The choice refits every candidate on blocks of the sweep, so it works on
  // the samples the session keeps; nothing is accumulated as they arrive.
  void add(const vision::CalibrationPoint& p) override;
  vision::CalibrationOutcome solve(const std::vector<vision::CalibrationPoint>& fit,
                                   const std::vector<vision::CalibrationPoint>& holdout) override;

 private:
  vision::ImageSize image_;
  vision::RefineOptions refine_;
  std::optional<SurveyedReference> reference_;
};

vision::CalibrationSample to_sample(const vision::CalibrationPoint& p);

// RMS of the held-out Euclidean errors from the figures (population std).
double rms_ed_m(const vision::ModelFigures& f);

}  // namespace tdh::service
