#pragma once
// The refined physical stereo model (fx, fy, cx, cy, k1, k2, R, t per camera).
//
// The DLT ignores lens distortion (thesis 3.2.1) and the thesis measures it
// separately with a checkerboard (3.7). Here distortion is estimated in situ
// from the same LED sweep: each camera's DLT 3x4 is decomposed into K [R | t]
// (thesis eq. 3-2 with zero skew) and then the reprojection error in observed
// (distorted) pixels is minimised over all 12 parameters with Levenberg-
// Marquardt and a robust (Cauchy) loss, so that a few per cent of wrong LED
// detections do not pull the model.
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>

namespace tdh::vision {

// K [R | t] from a 3x4 projection matrix (RQ decomposition of its left 3x3),
// signs fixed so that fx, fy > 0 and det R = +1; skew is dropped (the model
// has none) and k1 = k2 = 0. nullopt when the left 3x3 is singular.
std::optional<PinholeCamera> decompose_projection(const Mat34& P);

struct RefineOptions {
  int max_iterations = 30;        // LM iterations per robust round
  int robust_rounds = 3;          // scale re-estimated from the MAD between rounds
  double cauchy_c_sigmas = 2.385; // Cauchy width in units of the robust scale (95% efficiency)
  double min_scale_px = 1e-3;     // floor of the robust scale (noise-free data)
  double inlier_sigmas = 3.5;     // |residual| < 3.5 sigma: 99.8% of 2-D Gaussian detections are inliers
  // k2 is held at 0 by default: the in-situ sector covers only part of the
  // image (about x 265-590, y 100-340 px in the left camera of the default
  // rig), where r^4 is nearly a multiple of r^2. Measured over 8 sweeps of
  // 4,500 samples with 0.15 px noise and k1 = 0.06, the RMS relative error
  // of k1 is 9.5% with k2 estimated and 4.8% without it (2.5x worse for
  // both at k1 = 0.018), with the same 3-D accuracy.
  bool estimate_k2 = false;
  // The arm sag (thesis 6.1.5, ArmSag) estimated with both cameras in one
  // problem when every sample carries d2. Without it the sag's shear of the LED positions is
  // something a projective model absorbs and a physical camera cannot, and
  // the refined model inherits the bias (about 2.4 times the oracle's error
  // with the default 10 mm sag).
  bool estimate_arm_sag = true;
  // Where the sag is taken as zero (ArmSag); NaN: the largest d2 of the samples.
  double arm_sag_reference_d2_m = std::numeric_limits<double>::quiet_NaN();
  double arm_sag_min_span_m = 0.05;  // a smaller d2 spread cannot separate sag from pose
};

enum class RefineStatus : std::uint8_t { ok = 0, too_few_points, bad_initial_model, diverged };
const char* to_string(RefineStatus s);

struct CameraRefinement {
  RefineStatus status = RefineStatus::too_few_points;
  std::string reason;
  PinholeCamera camera;
  double rms_inlier_px = 0.0;  // RMS reprojection error (2-D norm) over the inliers
  double scale_px = 0.0;       // robust scale (MAD-based sigma of one coordinate)
  long inliers = 0;
  long points = 0;
  int iterations = 0;
  bool ok() const { return status == RefineStatus::ok; }
};

// Refines one camera from an initial physical camera. p1 in {1}, observed pixels.
CameraRefinement refine_camera(const PinholeCamera& initial, std::span<const Vec3> p1,
                               std::span<const Vec2> observed_px, const RefineOptions& opt = {});

// Residual of one point under a camera and its Jacobian with respect to the
// 12 parameters (fx, fy, cx, cy, k1, k2, dtheta (left-multiplied rotation
// increment, 3), t (3)); exposed for the tests' finite-difference check.
// Returns false when the point is not in front of the camera.
using Jacobian2x12 = Eigen::Matrix<double, 2, 12>;
bool reprojection_jacobian(const PinholeCamera& cam, const Vec3& p1, Vec2* predicted_px, Jacobian2x12* J);

struct RefineResult {
  RefineStatus status = RefineStatus::too_few_points;
  std::string reason;
  StereoModel model;  // method refined, figures filled (samples, rms_reproj_px, inliers)
  CameraRefinement left, right;
  std::string arm_sag_note;  // why the sag was not estimated, when it was not
  // When it was: its standard error (Gauss-Newton, scaled by the robust
  // pixel scale) and its multiple correlation with the cameras' parameters
  // (near 1: the cameras' pose could mimic it, the images do not measure it).
  double arm_sag_sigma_per_m = 0.0;
  double arm_sag_correlation = 0.0;
  bool ok() const { return status == RefineStatus::ok; }
};

// The refined stereo model from a sample set: DLT per camera (plain, on
// observed pixels) for the start, decomposition, then one robust LM over both
// cameras and the arm sag they share. Without the sag the two cameras share no
// parameter (the 3-D points are known), so a rigid-rig parametrisation (left
// pose + relative pose) would have the same minimum.
RefineResult refine_stereo(std::span<const CalibrationSample> samples, ImageSize image,
                           const RefineOptions& opt = {});
// The same from an existing DLT model (its H_left/H_right as start).
RefineResult refine_stereo(const StereoModel& dlt_model, std::span<const CalibrationSample> samples,
                           const RefineOptions& opt = {});

}  // namespace tdh::vision
