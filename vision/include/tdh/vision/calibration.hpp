#pragma once
// Linear stereo calibration (thesis 3.2 to 3.4) on top of the iterative least
// squares of least_squares.hpp.
//
// Calibration is done in the torso frame {1}: a sample's LED position p0 in
// {0} and the torso angle theta1 at capture give p1 = inv(0T1(theta1)) p0
// (eq. 2-4 / 4-2). Observed pixels are distorted; a linear model ignores lens
// distortion (3.2.1), so when a separately measured DistortionCorrection is
// given the observed pixels are undistorted first (3.7) and the model is a
// model of ideal pixels.
//
//   DltAccumulator   one camera, 11 parameters with alpha12 = 1 (eqs. 3-7 to
//                    3-15), two rows of eq. 3-24 per point.
//   SdltAccumulator  18 parameters (eqs. 3-31 to 3-36), y = (y_l + y_r) / 2,
//                    three rows of eq. 3-33 per point.
//   AffineAccumulator one weak-perspective camera, 8 parameters (thesis 2.4:
//                    eqs. 2-2, 2-3 without the scale factors; compared in 6.1.6).
//   dlt_hartley      homogeneous DLT with Hartley normalisation (null vector of
//                    the normalised design matrix), the numerically sound variant.
#include "tdh/vision/least_squares.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <vector>
#include <string>

namespace tdh::vision {

// One calibration observation: what the in-situ sweep pairs up (thesis 3.6.2).
struct CalibrationSample {
  Vec3 p0 = Vec3::Zero();      // LED position in {0}, m (forward kinematics)
  double theta1_rad = 0.0;     // torso angle at capture
  Vec2 left_px = Vec2::Zero();   // observed (distorted) pixels
  Vec2 right_px = Vec2::Zero();
  // Radial joint at capture (encoders), for the arm-sag estimate of the
  // refined model; NaN when unknown (a validation target, an old file).
  double d2_m = std::numeric_limits<double>::quiet_NaN();
};

// Where the LED really was by a model's knowledge: p0 lowered by the arm sag
// the model was solved with, when both the sag and d2 are known; else p0.
inline Vec3 reference_position(const CalibrationSample& s, const std::optional<ArmSag>& sag) {
  if (!sag || !std::isfinite(s.d2_m)) return s.p0;
  return s.p0 - Vec3(0.0, 0.0, sag->drop_m(s.d2_m));
}

// p1 = inv(0T1(theta1)) p0.
inline Vec3 torso_point(const CalibrationSample& s) { return base_to_torso(s.theta1_rad, s.p0); }

// The samples as three parallel arrays (torso-frame points, left and right
// pixels), the form the point-set solvers (Hartley DLT, refinement) take.
struct SampleArrays {
  std::vector<Vec3> p1;
  std::vector<Vec2> left_px;
  std::vector<Vec2> right_px;
};
SampleArrays split_samples(std::span<const CalibrationSample> samples);

// Observed -> ideal pixels through an optional correction (identity without one), thesis 3.7.
Vec2 apply_correction(const std::optional<DistortionCorrection>& c, const Vec2& observed_px);
// Ideal -> observed pixels (the forward distortion), identity without a correction.
Vec2 apply_distortion(const std::optional<DistortionCorrection>& c, const Vec2& ideal_px);

// Result of a single-camera linear solve: H with H(2,3) = 1.
struct DltSolution {
  LsStatus status = LsStatus::too_few_points;
  std::string reason;
  Mat34 H = Mat34::Zero();
  double rms_algebraic_px = 0.0;  // RMS of the residuals of eq. 3-10 (pixels scaled by w)
  long points = 0;
  bool ok() const { return status == LsStatus::ok; }
};

// The excitation limits of an affine camera: 8 unknowns, two rows per point,
// so 4 points in general position (a volume, as for the DLT) determine it.
inline ExcitationLimits affine_limits() {
  ExcitationLimits lim;
  lim.min_points = 4;
  return lim;
}

// Result of a single-camera affine solve: H = [A | b] over (0, 0, 0, 1).
struct AffineSolution {
  LsStatus status = LsStatus::too_few_points;
  std::string reason;
  Mat34 H = Mat34::Zero();
  double rms_px = 0.0;  // RMS of the pixel residuals (the rows are in pixels: no scale factor w)
  long points = 0;
  bool ok() const { return status == LsStatus::ok; }
};

// Per-camera affine (weak-perspective) accumulator, u = A X + b (thesis 2.4
// with w_l = w_r = 1, and 6.1.6 after Hollinghurst and Cipolla): the rows of
// eq. 3-24 without the terms in -u X, -v X,
//   [x y z 1 0 0 0 0] k = u
//   [0 0 0 0 x y z 1] k = v
// so Phi^T Phi = diag(S X4 X4^T, S X4 X4^T) and Phi^T V = (S u X4, S v X4):
// a subset of the DLT's sums, kept the same way (O(1), mergeable) and solved
// by the same LsAccumulator with its excitation checks.
class AffineAccumulator {
 public:
  explicit AffineAccumulator(std::optional<DistortionCorrection> correction = std::nullopt)
      : correction_(std::move(correction)) {}
  void add(const Vec3& p1, const Vec2& observed_px) { add_corrected(p1, apply_correction(correction_, observed_px)); }
  void add_corrected(const Vec3& p1, const Vec2& px) {
    const Eigen::Vector4d X4 = p1.homogeneous();
    m44_.noalias() += X4 * X4.transpose();
    bu_ += px.x() * X4;
    bv_ += px.y() * X4;
    btb_ += px.squaredNorm();
    spread_.add(p1);
  }
  AffineAccumulator& operator+=(const AffineAccumulator& o);
  long samples() const { return spread_.count(); }
  LsAccumulator<8> least_squares() const;
  const std::optional<DistortionCorrection>& correction() const { return correction_; }
  AffineSolution solve(const ExcitationLimits& lim = affine_limits()) const;

 private:
  friend class DltAccumulator;
  std::optional<DistortionCorrection> correction_;
  Eigen::Matrix4d m44_ = Eigen::Matrix4d::Zero();                                // S X4 X4^T
  Eigen::Vector4d bu_ = Eigen::Vector4d::Zero(), bv_ = Eigen::Vector4d::Zero();  // S u X4, S v X4
  double btb_ = 0.0;                                                             // S (u^2 + v^2)
  PointSpread spread_;
};

// Per-camera DLT accumulator, alpha12 = 1 (eq. 3-7), rows of eq. 3-24:
//   [x y z 1 0 0 0 0 -u x -u y -u z] k = u
//   [0 0 0 0 x y z 1 -v x -v y -v z] k = v
// Phi^T Phi of these rows has a block structure (X = (x, y, z), X4 = (X, 1)):
//   [S X4 X4^T      0        -S u X4 X^T          ]
//   [   0       S X4 X4^T    -S v X4 X^T          ]
//   [   .           .         S (u^2 + v^2) X X^T ]
// so the accumulator keeps those few moment sums (O(1), mergeable) instead of
// 121 products per row, and hands the assembled sums to LsAccumulator<11>
// for the excitation checks and the solve: the same numbers as adding the rows.
class DltAccumulator {
 public:
  explicit DltAccumulator(std::optional<DistortionCorrection> correction = std::nullopt)
      : correction_(std::move(correction)) {}
  // p1 in {1}, observed (distorted) pixels.
  void add(const Vec3& p1, const Vec2& observed_px) { add_corrected(p1, apply_correction(correction_, observed_px)); }
  // The same with the correction already applied (the stereo accumulator
  // corrects each pixel once for both the DLT and the SDLT sums).
  void add_corrected(const Vec3& p1, const Vec2& px);
  // Both accumulators must use the same correction (the merged sums would mix
  // pixel spaces otherwise); the caller guarantees it.
  DltAccumulator& operator+=(const DltAccumulator& o);
  long samples() const { return spread_.count(); }
  // The equivalent row-by-row accumulator (Phi^T Phi, Phi^T V of eq. 3-24).
  LsAccumulator<11> least_squares() const;
  const std::optional<DistortionCorrection>& correction() const { return correction_; }
  DltSolution solve(const ExcitationLimits& lim = {}) const;
  // The affine camera's sums are a subset of these (see AffineAccumulator):
  // the same sweep gives both models with no further accumulation.
  AffineAccumulator affine() const;

 private:
  std::optional<DistortionCorrection> correction_;
  Eigen::Matrix4d m44_ = Eigen::Matrix4d::Zero();                         // S X4 X4^T
  Eigen::Matrix<double, 4, 3> mu_ = Eigen::Matrix<double, 4, 3>::Zero();  // S u X4 X^T
  Eigen::Matrix<double, 4, 3> mv_ = Eigen::Matrix<double, 4, 3>::Zero();  // S v X4 X^T
  Mat3 mw_ = Mat3::Zero();                                                // S (u^2 + v^2) X X^T
  Eigen::Vector4d bu_ = Eigen::Vector4d::Zero(), bv_ = Eigen::Vector4d::Zero();  // S u X4, S v X4
  Vec3 bw_ = Vec3::Zero();                                                // S (u^2 + v^2) X
  double btb_ = 0.0;                                                      // S (u^2 + v^2)
  PointSpread spread_;
};

struct SdltSolution {
  LsStatus status = LsStatus::too_few_points;
  std::string reason;
  Mat54 H = Mat54::Zero();  // H(2,3) = H(4,3) = 1 (eq. 3-32)
  double rms_algebraic_px = 0.0;
  long points = 0;
  bool ok() const { return status == LsStatus::ok; }
};

// SDLT accumulator (eqs. 3-31 to 3-36), parameters phi1..phi18 of eq. 3-32,
// three rows of eq. 3-33 per point. Like the DLT, the accumulated products of
// the rows are kept as their distinct blocks (S X4 X4^T, S x_l X4 X^T,
// S y X4 X^T, S x_r X4 X^T, S x_l^2 X X^T, S y^2 X X^T, S x_r^2 X X^T and
// the right-hand sides); least_squares() assembles the 18x18 system.
class SdltAccumulator {
 public:
  SdltAccumulator(std::optional<DistortionCorrection> left = std::nullopt,
                  std::optional<DistortionCorrection> right = std::nullopt)
      : left_(std::move(left)), right_(std::move(right)) {}
  void add(const Vec3& p1, const Vec2& left_observed_px, const Vec2& right_observed_px) {
    add_corrected(p1, apply_correction(left_, left_observed_px), apply_correction(right_, right_observed_px));
  }
  void add_corrected(const Vec3& p1, const Vec2& left_px, const Vec2& right_px);
  SdltAccumulator& operator+=(const SdltAccumulator& o);
  long samples() const { return spread_.count(); }
  LsAccumulator<18> least_squares() const;
  SdltSolution solve(const ExcitationLimits& lim = {}) const;

 private:
  using Mat43 = Eigen::Matrix<double, 4, 3>;
  std::optional<DistortionCorrection> left_, right_;
  Eigen::Matrix4d m44_ = Eigen::Matrix4d::Zero();
  Mat43 mxl_ = Mat43::Zero(), my_ = Mat43::Zero(), mxr_ = Mat43::Zero();
  Mat3 nxl_ = Mat3::Zero(), ny_ = Mat3::Zero(), nxr_ = Mat3::Zero();
  Eigen::Vector4d bxl_ = Eigen::Vector4d::Zero(), by_ = Eigen::Vector4d::Zero(), bxr_ = Eigen::Vector4d::Zero();
  Vec3 cxl_ = Vec3::Zero(), cy_ = Vec3::Zero(), cxr_ = Vec3::Zero();  // S x_l^2 X, S y^2 X, S x_r^2 X
  double btb_ = 0.0;
  PointSpread spread_;
};

// Either a model or an error that says why there is none.
struct CalibrationResult {
  LsStatus status = LsStatus::too_few_points;
  std::string reason;  // "left camera: ..." etc.; empty when ok
  StereoModel model;   // meaningful only when ok()
  bool ok() const { return status == LsStatus::ok; }
};

// Stereo accumulator for the in-situ sweep: feeds both DLTs and the SDLT from
// each sample, so one pass over the data gives every linear model (the affine
// one from the DLTs' sums).
class StereoCalibrationAccumulator {
 public:
  StereoCalibrationAccumulator(std::optional<DistortionCorrection> left = std::nullopt,
                               std::optional<DistortionCorrection> right = std::nullopt)
      : left_(left), right_(right), sdlt_(left, right) {}
  void add(const CalibrationSample& s);
  StereoCalibrationAccumulator& operator+=(const StereoCalibrationAccumulator& o) {
    left_ += o.left_;
    right_ += o.right_;
    sdlt_ += o.sdlt_;
    return *this;
  }
  long samples() const { return sdlt_.samples(); }
  const DltAccumulator& left() const { return left_; }
  const DltAccumulator& right() const { return right_; }
  const SdltAccumulator& sdlt() const { return sdlt_; }

 private:
  DltAccumulator left_, right_;
  SdltAccumulator sdlt_;
};

// Builds a StereoModel of method dlt from two DLT solves (carrying the
// corrections into the model) or says which camera failed and why.
CalibrationResult solve_dlt(const DltAccumulator& left, const DltAccumulator& right, ImageSize image,
                            const ExcitationLimits& lim = {});
CalibrationResult solve_sdlt(const SdltAccumulator& acc, std::optional<DistortionCorrection> left,
                             std::optional<DistortionCorrection> right, ImageSize image,
                             const ExcitationLimits& lim = {});
CalibrationResult solve_dlt(const StereoCalibrationAccumulator& acc, ImageSize image, const ExcitationLimits& lim = {});
CalibrationResult solve_sdlt(const StereoCalibrationAccumulator& acc, ImageSize image,
                             const ExcitationLimits& lim = {});
// A StereoModel of method affine from two affine solves, or which camera
// failed and why. Beyond the per-camera checks, the two cameras must not view
// along one direction (their stacked 4x3 block of rank 3), or no point could
// be triangulated.
CalibrationResult solve_affine(const AffineAccumulator& left, const AffineAccumulator& right, ImageSize image,
                               const ExcitationLimits& lim = affine_limits());
CalibrationResult solve_affine(const StereoCalibrationAccumulator& acc, ImageSize image,
                               const ExcitationLimits& lim = affine_limits());

// Convenience over a sample set.
CalibrationResult calibrate_dlt(std::span<const CalibrationSample> samples, ImageSize image,
                                std::optional<DistortionCorrection> left = std::nullopt,
                                std::optional<DistortionCorrection> right = std::nullopt,
                                const ExcitationLimits& lim = {});
CalibrationResult calibrate_sdlt(std::span<const CalibrationSample> samples, ImageSize image,
                                 std::optional<DistortionCorrection> left = std::nullopt,
                                 std::optional<DistortionCorrection> right = std::nullopt,
                                 const ExcitationLimits& lim = {});
CalibrationResult calibrate_affine(std::span<const CalibrationSample> samples, ImageSize image,
                                   std::optional<DistortionCorrection> left = std::nullopt,
                                   std::optional<DistortionCorrection> right = std::nullopt,
                                   const ExcitationLimits& lim = affine_limits());

// Hartley-normalised homogeneous DLT of one camera (Hartley & Zisserman,
// "In defence of the eight-point algorithm", applied to resection): translate
// and scale the 2-D points to mean 0, RMS radius sqrt(2) and the 3-D points to
// mean 0, RMS radius sqrt(3), take the right singular vector of the smallest
// singular value of the 2N x 12 design matrix, denormalise, and rescale so
// that H(2,3) = 1 for comparison with the alpha12 = 1 DLT.
// It needs the point set (two passes: normalisation, then the 12x12 normal
// matrix of the normalised rows, whose smallest eigenvector is the null vector).
// Pixels are observed pixels, corrected first when `correction` is given.
DltSolution dlt_hartley(std::span<const Vec3> p1, std::span<const Vec2> observed_px,
                        const std::optional<DistortionCorrection>& correction = std::nullopt,
                        const ExcitationLimits& lim = {});
// Both cameras from a sample set; method dlt.
CalibrationResult calibrate_dlt_hartley(std::span<const CalibrationSample> samples, ImageSize image,
                                        std::optional<DistortionCorrection> left = std::nullopt,
                                        std::optional<DistortionCorrection> right = std::nullopt,
                                        const ExcitationLimits& lim = {});

}  // namespace tdh::vision
