#pragma once
// The arm-error correction from surveyed reference points (thesis 6.2.2: "fit
// polynomial functions to estimate the position of the end-effector. This
// requires sample known positions of the end-effector together with accurate
// encoders reading").
//
// At each reference pose the robot holds the LED tool still; the box records
// the joints and the pixels, and every LED's position was surveyed once by
// independent means. The difference between the survey and forward
// kinematics is the arm's error at that pose. It is fitted, in the torso's
// frame (it turns with the arm), by a low-order polynomial in the joints:
// u = (d2 - d2_mid) / d2_half and v = (a3 cos(theta3) - lateral_mid) /
// lateral_half, the gripper arm's sideways reach (a function of theta3 alone,
// which a sweep sample's position gives without the arm's length):
//   order 0: c                      (3 coefficients)
//   order 1: c + c_u u + c_v v      (9)
//   order 2: + c_uu u^2 + c_uv u v + c_vv v^2 (18)
// optionally with the tool's lean, a horizontal shift proportional to the
// LED's height h above the gripper (h l, 2 more): an arm that twists tilts
// the bar. The structure is chosen by leave-one-pose-out prediction error,
// so eight poses do not buy a quadratic they cannot support.
#include "tdh/vision/calibration.hpp"
#include "tdh/vision/kinematics.hpp"
#include "tdh/vision/stereo_model.hpp"

#include <cmath>
#include <span>
#include <string>
#include <vector>

namespace tdh::vision {

// The gripper arm's sideways reach a3 cos(theta3) of a point in {0}: its x in
// the torso's frame turned by theta1 (thesis eq. 2-1).
inline double lateral_reach_m(double theta1_rad, const Vec3& p0) {
  return std::cos(theta1_rad) * p0.x() + std::sin(theta1_rad) * p0.y();
}

// The fitted arm error: true = FK + error, components along {0}'s axes turned
// by theta1, plus the tool's lean: a horizontal shift of lean_per_m per metre
// of height above the gripper.
struct ArmPolynomial {
  int order = 1;  // 0: constant, 1: linear, 2: quadratic in (u, v)
  double d2_mid_m = 0.0, d2_half_m = 1.0, lateral_mid_m = 0.0, lateral_half_m = 1.0;
  std::vector<Vec3> coeffs;  // per term: 1, u, v, u^2, u v, v^2 (as many as the order has)
  Vec2 lean_per_m = Vec2::Zero();
  // A lean that changes with the joints (a gripper arm twisting with
  // theta3 tilts the tool's bar more the farther it turns): its slopes in u
  // and v, zero unless the leave-one-pose-out choice took them.
  Vec2 lean_u_per_m = Vec2::Zero(), lean_v_per_m = Vec2::Zero();
  bool has_lean() const { return !lean_per_m.isZero() || !lean_u_per_m.isZero() || !lean_v_per_m.isZero(); }
  bool has_varying_lean() const { return !lean_u_per_m.isZero() || !lean_v_per_m.isZero(); }
  // How it was measured, and the model's accuracy at the reference points
  // (their pixels triangulated against the survey).
  int poses = 0;
  long points = 0;
  double fit_rms_m = 0.0;
  double reference_mae_m = 0.0;
  double reference_max_m = 0.0;
  static int terms(int order) { return order <= 0 ? 1 : order == 1 ? 3 : 6; }
  Vec3 error_m(double theta1_rad, double d2_m, double lateral_m, double height_m) const {
    const double u = (d2_m - d2_mid_m) / d2_half_m, v = (lateral_m - lateral_mid_m) / lateral_half_m;
    const double t[6] = {1.0, u, v, u * u, u * v, v * v};
    Vec3 e = Vec3::Zero();
    for (std::size_t i = 0; i < coeffs.size() && i < 6; ++i) e += t[i] * coeffs[i];
    e.head<2>() += height_m * (lean_per_m + u * lean_u_per_m + v * lean_v_per_m);
    const double c = std::cos(theta1_rad), s = std::sin(theta1_rad);
    return {c * e.x() - s * e.y(), s * e.x() + c * e.y(), e.z()};
  }
  // The same for a sweep sample (position from FK, d2 known).
  Vec3 error_at(const CalibrationSample& s) const {
    return error_m(s.theta1_rad, s.d2_m, lateral_reach_m(s.theta1_rad, s.p0), s.p0.z());
  }
};

// One surveyed LED: the survey in {0}, the encoders, the LED's nominal
// height on the tool, and the pixels the box recorded.
struct ReferencePoint {
  Vec3 surveyed_p0 = Vec3::Zero();
  Joints joints;
  double led_height_m = 0.0;
  Vec2 left_px = Vec2::Zero();
  Vec2 right_px = Vec2::Zero();
  long line = 0;  // where it came from (a CSV line), for messages
};

struct ReferenceFitOptions {
  int min_poses = 6;
  // The poses' design (1, u, v) must have a condition number below this: a
  // set of poses along one line of the sector cannot tell u from v.
  double max_condition = 30.0;
  int max_order = 2;
  bool try_lean = true;
};

struct ReferenceFit {
  bool ok = false;
  std::string reason;  // when !ok: why the reference points were refused
  ArmPolynomial poly;
  int poses = 0;
  long points = 0;
  double fit_rms_m = 0.0;    // residual RMS of the chosen structure at the points
  double lopo_rms_m = 0.0;   // its leave-one-pose-out prediction RMS
};

// Fits the correction; refuses (ok = false, reason naming the cause) too few
// poses and poses that do not constrain the polynomial.
ReferenceFit fit_arm_polynomial(std::span<const ReferencePoint> points, const TdhGeometry& geometry,
                                const ReferenceFitOptions& opt = {});

// The sweep's samples with their positions corrected by the polynomial (the
// LED's height is p0's z: forward kinematics puts the gripper in z0 = 0);
// samples without d2 are left as they are.
std::vector<CalibrationSample> apply_arm_correction(std::span<const CalibrationSample> samples,
                                                    const ArmPolynomial& poly);

// When a reference point's survey and its images disagree too much to be
// the same point (a mistyped or mismeasured coordinate): by more than
// floor_m and by more than `sigmas` times what the images and the survey
// explain there. The images' part is the point's own triangulation
// uncertainty, the model's reprojection noise propagated through its
// triangulation at that place, along the disagreement. The default world's
// far points triangulate to about 4 mm in depth at 0.2 px (a 53 cm baseline
// at 2.7 m), so a perfect survey disagrees with them by up to 10 mm, while
// 2 cm across the line of sight, where the images are good to a millimetre,
// is a typo on any rig.
struct ReferenceBound {
  double floor_m = 0.010;
  double sigmas = 5.0;
  // ... or this many times the points' median disagreement in sigmas, when
  // that is larger (a model slightly off everywhere; about 0.7 for noise alone).
  double median_multiple = 5.0;
  double survey_sigma_m = 0.001;  // per coordinate
};

// Accuracy of a model at reference points: its triangulation of their
// pixels against the survey (mean, RMS and largest Euclidean error), the
// line of the worst point, and the point that exceeds its bound the most.
struct ReferenceAccuracy {
  long n = 0;
  double mae_m = 0.0, rms_m = 0.0, max_m = 0.0;
  long worst_line = 0;
  // The point with the largest error relative to its allowance
  // max(floor_m, max(sigmas, median_multiple * median) * sigma): refused
  // when that ratio is above 1.
  bool refused = false;
  long refused_line = 0;
  double refused_error_m = 0.0, refused_allowance_m = 0.0, refused_sigma_m = 0.0;
  double refused_sigmas = 0.0;  // the multiple of sigma the bound used
  double median_sigmas = 0.0;   // the points' median disagreement over their sigma
};
ReferenceAccuracy reference_accuracy(const StereoModel& model, std::span<const ReferencePoint> pts,
                                     const ReferenceBound& bound = {});

// Joint set-points that put the real gripper (FK plus the fitted error at
// h = 0) at the target: IK of the target less the error, iterated (the
// error changes slowly with the joints, so three rounds reach 0.1 mm).
IkResult inverse_compensated(const TdhGeometry& geom, const ArmPolynomial& poly, const Vec2& target_xy0,
                             double theta3_rad);

}  // namespace tdh::vision
