#pragma once
// Shared by the tdh-calib subcommands: the solve pipeline over a sample CSV
// (streamed for the linear models), sample conversion and the oracle model.
#include "tdh/config/model_file.hpp"
#include "tdh/config/samples_csv.hpp"
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/refine.hpp"
#include "tdh/vision/evaluation.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace tdh::calib {

// Bad input that is not a file format error (a degenerate point set, points
// behind a camera): exit status 2 with this message.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

vision::CalibrationSample to_sample(const config::SampleRow& r);
std::vector<vision::CalibrationSample> read_calibration_samples(const std::string& file);

struct SolveRequest {
  std::string samples_file;
  vision::ModelMethod method = vision::ModelMethod::dlt;
  std::optional<config::DistortionPair> distortion;  // linear models only
  std::optional<std::string> holdout_file;           // the automatic accuracy test (thesis 6.2.1)
  vision::ImageSize image;
  vision::RefineOptions refine;                      // refined only (arm sag order and reference)
};

// Solves the model, checks that every calibration point lies in front of both
// cameras under it, fills the figures (residuals, and the holdout accuracy
// when a holdout file is given). Throws config::ConfigError for bad files and
// InputError for data that cannot give a model; never writes anything.
vision::StereoModel solve(const SolveRequest& req);

// The true rig as a refined model: the oracle of the accuracy report.
vision::StereoModel oracle_model(const vision::StereoRig& rig);
config::DistortionPair true_distortion(const vision::StereoRig& rig);

// Fills the holdout figures of `model` from `holdout` samples.
void set_holdout_figures(vision::StereoModel& model, const std::vector<vision::CalibrationSample>& holdout);

}  // namespace tdh::calib
