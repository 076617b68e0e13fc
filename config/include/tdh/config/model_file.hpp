#pragma once
// Stereo model files (YAML, `format: 1`) and the separately measured lens
// distortion file of thesis 3.7 that the linear models can be corrected with.
//
// Model file:
//   format: 1
//   method: dlt | sdlt | refined | affine
//   image: {width: 640, height: 480}
//   cameras: {left_serial, right_serial}                       (optional: the calibrated camera pair)
//   figures: {samples, rms_reproj_px, inliers, holdout_samples, mae_ed_m, std_ed_m, max_ed_m}
//   dlt:     {H_left: 3x4, H_right: 3x4}                       (method dlt)
//   sdlt:    {H: 5x4}                                          (method sdlt)
//   affine:  {A_left: 2x4, A_right: 2x4}   u = A X + b, rows [A | b]  (method affine)
//   distortion_correction: {left: CAM, right: CAM}             (optional, linear models only)
//   refined: {left: CAMERA, right: CAMERA}                     (method refined)
//     CAMERA = {fx, fy, cx, cy, k1, k2, R: 3x3, t: [3]}        (R, t: {1} -> camera)
//   arm_polynomial: {order, d2_mid_m, d2_half_m, lateral_mid_m, lateral_half_m,
//                    coefficients_m: [[x, y, z], ...], lean_per_m: [x, y], poses, points,
//                    fit_rms_m, reference_mae_m, reference_max_m}
//                    (optional: the arm error fitted to surveyed reference points, thesis 6.2.2)
//   choice: {candidate, reason, arm_uncertainty_m}             (optional: why this model was proposed, and
//                                                               the arm model's standard uncertainty, m)
//
// Distortion file (thesis 3.7, measured offline per camera):
//   format: 1
//   left:  {fx, fy, cx, cy, k1, k2}     px, px, px, px, -, -
//   right: {fx, fy, cx, cy, k1, k2}
//
// Every number is written with 17 significant digits, so a model reloads
// bit-exactly. Loading validates every key and throws ConfigError naming the
// file and the dotted key; saving is atomic (write_file_atomic), so a failure
// never leaves a half-written or replaced model.
#include "tdh/config/config_error.hpp"
#include "tdh/vision/arm_reference.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <limits>
#include <optional>
#include <string>

namespace tdh::config {

inline constexpr int kModelFormat = 1;

std::string format_model(const vision::StereoModel& model);
// `name` stands in for the file name in error messages.
vision::StereoModel parse_model(const std::string& text, const std::string& name);
vision::StereoModel load_model(const std::string& path);
void save_model(const std::string& path, const vision::StereoModel& model);

// What a calibration records beside the cameras: the surveyed arm error the
// sweep's positions were corrected with (and the set-points are), which
// candidate was proposed and why, and which two cameras it was made with.
// The cameras a model was calibrated with, by serial number (GigE Vision
// sources report them; empty: not known). A model describes these two
// cameras' poses and lenses and no others (thesis 1.4: a camera replaced on
// site needs a new calibration, or the operator's word that it sits as the
// old one did).
struct CameraSerials {
  std::string left, right;
  bool known() const { return !left.empty() && !right.empty(); }
  bool operator==(const CameraSerials&) const = default;
};

struct ModelNotes {
  std::optional<vision::ArmPolynomial> arm_poly;
  std::string choice;
  std::string choice_reason;
  // The arm model's standard uncertainty at its largest, m (the in-situ
  // term's jackknife error at full retraction, or the surveyed polynomial's
  // leave-one-pose-out RMS); NaN: no arm model, or not recorded.
  double arm_uncertainty_m = std::numeric_limits<double>::quiet_NaN();
  CameraSerials cameras;
};
std::string format_model(const vision::StereoModel& model, const ModelNotes& notes);
void save_model(const std::string& path, const vision::StereoModel& model, const ModelNotes& notes);
ModelNotes parse_model_notes(const std::string& text, const std::string& name);
ModelNotes load_model_notes(const std::string& path);

struct DistortionPair {
  vision::DistortionCorrection left;
  vision::DistortionCorrection right;
};

std::string format_distortion(const DistortionPair& d);
DistortionPair parse_distortion(const std::string& text, const std::string& name);
DistortionPair load_distortion(const std::string& path);
void save_distortion(const std::string& path, const DistortionPair& d);

}  // namespace tdh::config
