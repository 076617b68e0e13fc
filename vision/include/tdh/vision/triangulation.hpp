#pragma once
// 3-D position from a stereo pixel pair (thesis 4.3), for every model method,
// and the projective quantities the pipe detector needs (epipolar geometry,
// predicted pixels: the "evaluation" rows of Tables 3-1 and 3-2).
// Points are in the torso frame {1}; map to {0} with torso_to_base (eq. 4-1).
#include "tdh/vision/stereo_model.hpp"

#include <cstdint>
#include <optional>
#include <utility>

namespace tdh::vision {

enum class CameraSide : std::uint8_t { left, right };

enum class TriangulationStatus : std::uint8_t {
  ok = 0,
  behind_camera,   // the solution lies behind (or on the plane of) a camera
  degenerate,      // the system has no unique solution (rays parallel, singular model)
  invalid_input,   // NaN or infinite pixels
};
const char* to_string(TriangulationStatus s);

struct Triangulation {
  TriangulationStatus status = TriangulationStatus::invalid_input;
  Vec3 p1 = Vec3::Zero();  // in {1}, m
  bool ok() const { return status == TriangulationStatus::ok; }
};

// Dispatches on model.method:
//   dlt      linear method with the rows (P_row1 - x P_row3) X = 0,
//            (P_row2 - y P_row3) X = 0 for both cameras (DESIGN.md sec. 4;
//            eq. 4-6 of the thesis drops the x, y factors), solved as a 4x3 LS;
//   sdlt     right null vector of Omega (eqs. 4-8, 4-9), y = (y_l + y_r) / 2;
//   affine   linear least squares over the four image coordinates,
//            [A_l; A_r] X = (u_l - b_l, u_r - b_r); an affine camera has no
//            depth sign, so no point is ever behind one;
//   refined  undistort both, linear on undistorted pixels, then Gauss-Newton
//            on the reprojection error in observed pixels.
// Pixels are observed (distorted); linear models apply their corrections.
Triangulation triangulate(const StereoModel& model, const Vec2& left_observed_px, const Vec2& right_observed_px);

// The individual methods, on pixels already in the model's ideal space.
Triangulation triangulate_linear(const Mat34& P_left, const Mat34& P_right, const Vec2& left_px, const Vec2& right_px);
Triangulation triangulate_sdlt(const Mat54& H, const Vec2& left_px, const Vec2& right_px);
// P = [A | b] over (0, 0, 0, 1) for each camera.
Triangulation triangulate_affine(const Mat34& P_left, const Mat34& P_right, const Vec2& left_px, const Vec2& right_px);
Triangulation triangulate_refined(const PinholeCamera& left, const PinholeCamera& right,
                                  const Vec2& left_observed_px, const Vec2& right_observed_px,
                                  int gauss_newton_iterations = 3);

// Points of one image against a line of the other: the pipe locator's
// stereo points (every band point of a band pair against the other image's
// band line, some 650 a default frame). The point is where the pixel's ray
// meets the plane through the other camera's centre and its line. For a
// pixel and the point of that line on its epipolar line the two rays meet
// there, so this is triangulate_linear's point for the pair, without its
// least-squares solve (a default pair 663 -> 587 us). For
// finite cameras only (dlt, refined): ok() is false when a matrix has no
// centre (affine); SDLT's per-camera matrices are not its triangulation.
class LineTriangulator {
 public:
  LineTriangulator() = default;
  LineTriangulator(const Mat34& P_left, const Mat34& P_right);
  bool ok() const { return ok_; }
  // The plane (homogeneous, in {1}) through camera `side`'s centre and its
  // image line x = a + b y, in ideal pixels.
  Eigen::Vector4d plane_of_line(CameraSide side, double a, double b) const;
  // Where the ray of ideal pixel u of camera `side` meets `plane`: false when
  // the ray runs along the plane (the rays nearly parallel) or the point is
  // behind either camera (triangulate_linear's behind_camera).
  bool meet(CameraSide side, const Vec2& u, const Eigen::Vector4d& plane, Vec3& p1) const;

 private:
  bool ok_ = false;
  Mat34 P_[2];
  Vec3 centre_[2];
  Eigen::Matrix3d ray_of_pixel_[2];  // inverse of P's left 3x3: a pixel's ray direction
  double det_sign_[2] = {1.0, 1.0};  // sign of its determinant: which way a camera looks
};

// Observed -> ideal pixels for one camera of a model: the correction of a
// linear model (identity without one), the refined camera's own distortion.
Vec2 undistort_observed(const StereoModel& model, CameraSide side, const Vec2& observed_px);
// Ideal -> observed pixels (the inverse of undistort_observed).
Vec2 distort_ideal(const StereoModel& model, CameraSide side, const Vec2& ideal_px);

// 3x4 projection matrices of a model on ideal (undistorted) pixels.
// dlt: H_left, H_right; affine: the same, third row (0, 0, 0, 1); refined: K [R | t]. SDLT has no exact per-camera
// matrix: its middle row is alpha_row2 + beta_row2 and y is shared (eq. 3-31);
// under the model's own assumption y_l = y_r with equal scale factors
// (w_l = w_r, exact for a parallel rig), the left camera is
// [H_row0; H_row1 / 2; H_row2] and the right [H_row3; H_row1 / 2; H_row4].
std::pair<Mat34, Mat34> projection_matrices(const StereoModel& model);

// Fundamental matrix on ideal pixels, x_r^T F x_l = 0, from the two 3x4
// matrices: F = [e_r]_x P_r P_l^+ (e_r = P_r C_l, C_l the left centre);
// normalised to unit Frobenius norm. For SDLT, from the matrices above.
Eigen::Matrix3d fundamental_matrix(const StereoModel& model);

// Predicted observed pixels of a point in {1} (Tables 3-1/3-2, evaluation
// row); nullopt when the point is behind either camera.
std::optional<std::pair<Vec2, Vec2>> project_model(const StereoModel& model, const Vec3& p1);

}  // namespace tdh::vision
