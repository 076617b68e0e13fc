#pragma once
// Shared by the tdh-calib subcommands: the solve pipeline over a sample CSV
// (streamed for the linear models), sample conversion and the oracle model.
#include "tdh/config/model_file.hpp"
#include "tdh/config/samples_csv.hpp"
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/refine.hpp"
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/model_choice.hpp"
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
  bool choose = false;  // --method auto: the candidate the evidence favours (model_choice.hpp)
  std::optional<config::DistortionPair> distortion;  // linear models only
  std::optional<std::string> holdout_file;           // the automatic accuracy test (thesis 6.2.1)
  vision::ImageSize image;
  vision::RefineOptions refine;                      // refined only (arm sag order and reference)
  // Surveyed reference points (thesis 6.2.2): the arm-error polynomial
  // corrects the sweep's positions in place of the in-situ sag.
  std::optional<std::string> reference_file;
  // The forward kinematics of the reference poses and the tool's LED
  // heights. Unless given (--a3, --led-heights), both are read from the
  // sweep itself when its positions are the forward kinematics of its
  // joints (tool_of_sweep); these defaults apply only when they are not.
  vision::TdhGeometry geometry;
  std::vector<double> led_heights_m{0.085, 0.185, 0.285, 0.385};
  bool a3_given = false;
  bool led_heights_given = false;
  // A reference point whose triangulation is farther than this from its
  // survey is a wrong survey (a typo), and the reference is refused.
  double reference_bound_m = 0.010;
  double survey_sigma_m = 0.001;                     // the survey's stated accuracy per coordinate
};

// The arm and tool a sweep was recorded with, read back from its rows. The
// box writes each sample's x0,y0,z0 as the forward kinematics of the joints
// in its d2 (and theta3) columns plus the LED's height on the tool (z0 = 0
// is the gripper plane, thesis Table 2-1), so the arm length a3 and the LED
// heights are in the file: a survey of another arm or tool needs no option.
struct SweepTool {
  bool consistent = false;  // every row with joints fits one a3 and one of a few heights
  double a3_m = 0.0;
  std::vector<double> led_heights_m;
  long rows = 0;            // rows with joints
  std::string why;          // when not consistent
};
SweepTool tool_of_sweep(const std::vector<config::SampleRow>& rows);

// What solve() found worth telling besides the model: the notes for the
// model file, the warnings, and the choice's evidence (printed by the tools).
struct SolveNotes {
  config::ModelNotes model;
  std::vector<std::string> warnings;
  std::optional<vision::ModelChoice> choice;
};

using config::read_reference_points;
using vision::reference_accuracy;
using vision::ReferenceAccuracy;

// Solves the model, checks that every calibration point lies in front of both
// cameras under it, fills the figures (residuals, and the holdout accuracy
// when a holdout file is given). Throws config::ConfigError for bad files and
// InputError for data that cannot give a model; never writes anything.
vision::StereoModel solve(const SolveRequest& req, SolveNotes* notes = nullptr);

// The true rig as a refined model: the oracle of the accuracy report.
vision::StereoModel oracle_model(const vision::StereoRig& rig);
config::DistortionPair true_distortion(const vision::StereoRig& rig);

// Fills the holdout figures of `model` from `holdout` samples (their FK
// positions corrected by the surveyed arm error when there is one).
void set_holdout_figures(vision::StereoModel& model, const std::vector<vision::CalibrationSample>& holdout,
                         const std::optional<vision::ArmPolynomial>& arm = std::nullopt);

}  // namespace tdh::calib
