#pragma once
// The in-situ calibration's solver (vision::CalibrationSolver) on top of the
// calibration code: fit samples go into the stereo accumulator as they
// arrive (both DLTs and the SDLT, thesis 3.3.3, O(1) memory); at DONE the
// linear models are solved, the refined model is started from the DLT and
// refined robustly on the kept samples, and every model that solved is run
// through the accuracy test on the held-out samples (thesis 6.2.1). The
// refined model is the one installed when it converged; otherwise the linear
// model with the smaller held-out error.
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/calibration_session.hpp"
#include "tdh/vision/refine.hpp"

#include <memory>

namespace tdh::service {

class StereoCalibrationSolver : public vision::CalibrationSolver {
 public:
  StereoCalibrationSolver(vision::ImageSize image, vision::RefineOptions refine = {});
  void add(const vision::CalibrationPoint& p) override;
  vision::CalibrationOutcome solve(const std::vector<vision::CalibrationPoint>& fit,
                                   const std::vector<vision::CalibrationPoint>& holdout) override;

 private:
  vision::ImageSize image_;
  vision::RefineOptions refine_;
  vision::StereoCalibrationAccumulator acc_;
};

vision::CalibrationSample to_sample(const vision::CalibrationPoint& p);

// RMS of the held-out Euclidean errors from the figures (population std).
double rms_ed_m(const vision::ModelFigures& f);

}  // namespace tdh::service
