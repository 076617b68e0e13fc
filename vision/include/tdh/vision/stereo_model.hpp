#pragma once
// The stereo camera models the box can hold (thesis chapter 3), as plain data.
// Solvers live in calibration.hpp, triangulation in triangulation.hpp, and the
// YAML model file format in config/ (model_file.hpp).
//
//   DLT      two 3x4 matrices H_l, H_r with alpha12 = beta12 = 1 (eqs. 3-7, 3-8)
//   SDLT     one 5x4 matrix H with H(2,3) = H(4,3) = 1, 18 parameters (eq. 3-32)
//   affine   two weak-perspective cameras u = A X + b, 8 parameters each: eqs. 2-2 and
//            2-3 with the scale factors w dropped (thesis 2.4 and 6.1.6); held as
//            H_left, H_right with the third row (0, 0, 0, 1)
//   refined  two physical cameras (fx, fy, cx, cy, k1, k2, R, t), distortion estimated in situ
//
// DLT, SDLT and affine are linear models: observed pixels are first corrected with a
// separately measured radial distortion (thesis 3.7) when one is given.
#include "tdh/vision/camera_model.hpp"

#include <Eigen/Core>

#include <optional>
#include <string>

namespace tdh::vision {

using Mat54 = Eigen::Matrix<double, 5, 4>;

enum class ModelMethod { dlt, sdlt, refined, affine };
const char* to_string(ModelMethod m);
std::optional<ModelMethod> model_method_from_string(const std::string& s);

// Radial distortion measured offline for a linear model (thesis 3.7): the
// principal point it is centred on and a focal length that normalises radii.
struct DistortionCorrection {
  double fx = 875.0, fy = 875.0, cx = 319.5, cy = 239.5;
  RadialDistortion dist;
};

// Figures of the fit and of the automatic accuracy test (thesis 6.2.1).
struct ModelFigures {
  long samples = 0;             // samples used by the solve
  double rms_reproj_px = 0.0;   // reprojection RMS on the solve samples (inliers for refined)
  long inliers = 0;             // refined: samples kept by the robust loss
  long holdout_samples = 0;     // accuracy test
  double mae_ed_m = 0.0;        // mean Euclidean 3-D error on the held-out samples
  double std_ed_m = 0.0;
  double max_ed_m = 0.0;
};

// Systematic arm error estimated in situ (thesis 6.1.5 and 6.2.2): the
// gripper drops below its forward-kinematics height as the radial joint
// retracts. With the retraction u = reference_d2_m - d2 the drop is
//   drop(u) = drop_per_m u   (m; true z = FK z - drop),
// zero at the reference extension. A drop that is the same everywhere cannot
// be told apart from the cameras sitting higher, so the reference (where
// forward kinematics is taken as exact) pins it. Linear, as the polynomial a
// 60 cm sweep determines well: a quadratic term traded off against the
// cameras' intrinsics (26 % above the oracle's error in a unit test, against
// 3 % for the linear term).
struct ArmSag {
  double reference_d2_m = 0.0;
  double drop_per_m = 0.0;  // m of drop per m of retraction
  double drop_m(double d2_m) const { return drop_per_m * (reference_d2_m - d2_m); }
};

struct StereoModel {
  ModelMethod method = ModelMethod::dlt;
  ImageSize image;
  // DLT; affine: [A | b] over the row (0, 0, 0, 1), the homogeneous form of
  // an affine camera, so that projection_matrices() serves every method.
  Mat34 H_left = Mat34::Zero();
  Mat34 H_right = Mat34::Zero();
  // SDLT
  Mat54 H = Mat54::Zero();
  // Linear models only: corrections applied to observed pixels before use.
  std::optional<DistortionCorrection> correction_left;
  std::optional<DistortionCorrection> correction_right;
  // Refined
  PinholeCamera left;
  PinholeCamera right;
  // Refined only, when the sweep's samples carried d2: the arm sag it was
  // solved with (the model's frame is the true {0}, not the sagging FK one).
  std::optional<ArmSag> arm_sag;
  ModelFigures figures;
};

}  // namespace tdh::vision
