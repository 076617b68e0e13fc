#include "tdh/vision/triangulation.hpp"

#include "tdh/vision/calibration.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <cmath>

namespace tdh::vision {

namespace {

Triangulation fail(TriangulationStatus s) {
  Triangulation t;
  t.status = s;
  return t;
}

// Depth sign of X for P = [M | p4] (Hartley & Zisserman 6.2.3): a point is in
// front of the camera when det(M) * w > 0 with w = P_row3 X. The normalisation
// H(2,3) = 1 of the DLT fixes the scale but not the sign of P, so the sign of
// det(M) has to be included.
bool in_front(const Mat34& P, const Vec3& X) {
  const double w = P.row(2).head<3>().dot(X) + P(2, 3);
  const double det = P.leftCols<3>().determinant();
  return det * w > 0.0;
}

// The per-camera 3x4 matrices of an SDLT under its own y_l = y_r, w_l = w_r
// assumption (see the header).
std::pair<Mat34, Mat34> sdlt_camera_matrices(const Mat54& H) {
  Mat34 l, r;
  l.row(0) = H.row(0);
  l.row(1) = 0.5 * H.row(1);
  l.row(2) = H.row(2);
  r.row(0) = H.row(3);
  r.row(1) = 0.5 * H.row(1);
  r.row(2) = H.row(4);
  return {l, r};
}

const std::optional<DistortionCorrection>& correction(const StereoModel& m, CameraSide side) {
  return side == CameraSide::left ? m.correction_left : m.correction_right;
}

// The least-squares point of the four image rows M X = b through the normal
// equations; false when they do not fix a point (the rays are parallel).
bool least_squares_point(const Eigen::Matrix<double, 4, 3>& M, const Eigen::Vector4d& b, Vec3& p) {
  Eigen::LDLT<Eigen::Matrix3d> ldlt(M.transpose() * M);
  const Eigen::Vector3d d = ldlt.vectorD();
  if (ldlt.info() != Eigen::Success || !(d.minCoeff() > 1e-14 * d.maxCoeff())) return false;
  p = ldlt.solve(M.transpose() * b);
  return p.allFinite();
}

}  // namespace

const char* to_string(TriangulationStatus s) {
  switch (s) {
    case TriangulationStatus::ok: return "ok";
    case TriangulationStatus::behind_camera: return "behind_camera";
    case TriangulationStatus::degenerate: return "degenerate";
    case TriangulationStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

Triangulation triangulate_linear(const Mat34& Pl, const Mat34& Pr, const Vec2& l, const Vec2& r) {
  if (!l.allFinite() || !r.allFinite()) return fail(TriangulationStatus::invalid_input);
  // (P_row1 - x P_row3) X = 0, (P_row2 - y P_row3) X = 0 per camera
  // (DESIGN.md sec. 4), with X = (x1, y1, z1, 1): a 4x3 least-squares system.
  Eigen::Matrix<double, 4, 4> A;
  A.row(0) = Pl.row(0) - l.x() * Pl.row(2);
  A.row(1) = Pl.row(1) - l.y() * Pl.row(2);
  A.row(2) = Pr.row(0) - r.x() * Pr.row(2);
  A.row(3) = Pr.row(1) - r.y() * Pr.row(2);
  // Row equilibration: each row is an image-plane equation in pixels times
  // the depth; scaling rows to unit norm weights the cameras alike.
  for (int i = 0; i < 4; ++i) {
    const double n = A.row(i).head<3>().norm();
    if (!(n > 0.0)) return fail(TriangulationStatus::degenerate);
    A.row(i) /= n;
  }
  const Eigen::Matrix<double, 4, 3> M = A.leftCols<3>();
  const Eigen::Vector4d b = -A.col(3);
  Triangulation t;
  if (!least_squares_point(M, b, t.p1)) return fail(TriangulationStatus::degenerate);
  if (!in_front(Pl, t.p1) || !in_front(Pr, t.p1)) return fail(TriangulationStatus::behind_camera);
  t.status = TriangulationStatus::ok;
  return t;
}

LineTriangulator::LineTriangulator(const Mat34& P_left, const Mat34& P_right) : P_{P_left, P_right} {
  ok_ = true;
  for (int s = 0; s < 2; ++s) {
    const Eigen::Matrix3d M = P_[s].leftCols<3>();
    const double det = M.determinant();
    // A finite camera: M invertible (an affine one's last row is zero).
    if (!(std::abs(det) > 1e-12 * std::pow(M.norm(), 3))) {
      ok_ = false;
      return;
    }
    ray_of_pixel_[s] = M.inverse();
    centre_[s] = -ray_of_pixel_[s] * P_[s].col(3);
    det_sign_[s] = det > 0.0 ? 1.0 : -1.0;
  }
}

Eigen::Vector4d LineTriangulator::plane_of_line(CameraSide side, double a, double b) const {
  return P_[side == CameraSide::left ? 0 : 1].transpose() * Eigen::Vector3d(1.0, -b, -a);
}

bool LineTriangulator::meet(CameraSide side, const Vec2& u, const Eigen::Vector4d& plane, Vec3& p1) const {
  if (!ok_ || !u.allFinite()) return false;
  const int s = side == CameraSide::left ? 0 : 1;
  // X = C + t d with M d = (u, 1): P (X, 1) = t (u, 1), so t is this
  // camera's projective depth w.
  const Vec3 d = ray_of_pixel_[s] * Vec3(u.x(), u.y(), 1.0);
  const Vec3 n = plane.head<3>();
  const double den = n.dot(d);
  if (!(std::abs(den) > 1e-12 * n.norm() * d.norm())) return false;
  const double t = -(n.dot(centre_[s]) + plane(3)) / den;
  p1 = centre_[s] + t * d;
  if (!p1.allFinite()) return false;
  // In front of both cameras, as in_front: w det(M) > 0.
  const Mat34& Q = P_[1 - s];
  const double w_other = Q.row(2).head<3>().dot(p1) + Q(2, 3);
  return t * det_sign_[s] > 0.0 && w_other * det_sign_[1 - s] > 0.0;
}

Triangulation triangulate_affine(const Mat34& Pl, const Mat34& Pr, const Vec2& l, const Vec2& r) {
  if (!l.allFinite() || !r.allFinite()) return fail(TriangulationStatus::invalid_input);
  // Each row is an image coordinate in pixels, with no scale factor w to
  // equilibrate: the plain least-squares point minimises the reprojection
  // error, the maximum-likelihood point for isotropic pixel noise.
  Eigen::Matrix<double, 4, 3> M;
  M << Pl.topLeftCorner<2, 3>(), Pr.topLeftCorner<2, 3>();
  const Eigen::Vector4d b(l.x() - Pl(0, 3), l.y() - Pl(1, 3), r.x() - Pr(0, 3), r.y() - Pr(1, 3));
  Triangulation t;
  if (!least_squares_point(M, b, t.p1)) return fail(TriangulationStatus::degenerate);
  t.status = TriangulationStatus::ok;
  return t;
}

Triangulation triangulate_sdlt(const Mat54& H, const Vec2& l, const Vec2& r) {
  if (!l.allFinite() || !r.allFinite()) return fail(TriangulationStatus::invalid_input);
  const double y = 0.5 * (l.y() + r.y());
  // Omega of eq. 4-8: rows H0 - x_l H2, H1 - y (H2 + H4), H3 - x_r H4.
  Eigen::Matrix<double, 3, 4> omega;
  omega.row(0) = H.row(0) - l.x() * H.row(2);
  omega.row(1) = H.row(1) - y * (H.row(2) + H.row(4));
  omega.row(2) = H.row(3) - r.x() * H.row(4);
  // Right null vector (eq. 4-9) by SVD; a 4x4 full V of a 3x4 matrix.
  Eigen::JacobiSVD<Eigen::Matrix<double, 3, 4>> svd(omega, Eigen::ComputeFullV);
  const Eigen::Vector4d v = svd.matrixV().col(3);
  const Eigen::Vector3d sv = svd.singularValues();
  if (!(sv(2) > 1e-12 * sv(0)) || !(std::abs(v(3)) > 1e-12 * v.head<3>().norm())) {
    return fail(TriangulationStatus::degenerate);
  }
  Triangulation t;
  t.p1 = v.head<3>() / v(3);
  // In front of both cameras, judged on the per-camera 3x4 matrices of the
  // SDLT (see projection_matrices): w_l and w_r are rows 3 and 5 of H.
  const auto [Pl, Pr] = sdlt_camera_matrices(H);
  if (!in_front(Pl, t.p1) || !in_front(Pr, t.p1)) return fail(TriangulationStatus::behind_camera);
  t.status = TriangulationStatus::ok;
  return t;
}

Triangulation triangulate_refined(const PinholeCamera& left, const PinholeCamera& right, const Vec2& lo,
                                  const Vec2& ro, int iterations) {
  if (!lo.allFinite() || !ro.allFinite()) return fail(TriangulationStatus::invalid_input);
  const Vec2 lu = undistort_pixel(left, lo);
  const Vec2 ru = undistort_pixel(right, ro);
  Triangulation t = triangulate_linear(left.projection_matrix(), right.projection_matrix(), lu, ru);
  if (!t.ok()) return t;
  // Gauss-Newton on the reprojection error in observed pixels: the linear
  // solution minimises an algebraic error; this makes it the maximum-
  // likelihood point for isotropic pixel noise.
  Vec3 X = t.p1;
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    for (int c = 0; c < 2; ++c) {
      const PinholeCamera& cam = c == 0 ? left : right;
      const Vec2& obs = c == 0 ? lo : ro;
      const Vec3 pc = cam.to_camera(X);
      if (!(pc.z() > 1e-3)) return fail(TriangulationStatus::behind_camera);
      const double iz = 1.0 / pc.z();
      const double xn = pc.x() * iz, yn = pc.y() * iz;
      const double r2 = xn * xn + yn * yn;
      const double k1 = cam.dist.k1, k2 = cam.dist.k2;
      const double f = 1.0 + k1 * r2 + k2 * r2 * r2;
      const double df = k1 + 2.0 * k2 * r2;  // d f / d r2
      const Vec2 pred(cam.fx * xn * f + cam.cx, cam.fy * yn * f + cam.cy);
      // d(xd, yd)/d(xn, yn)
      Eigen::Matrix2d D;
      D << f + 2.0 * xn * xn * df, 2.0 * xn * yn * df,  //
          2.0 * xn * yn * df, f + 2.0 * yn * yn * df;
      Eigen::Matrix<double, 2, 3> dn;
      dn << iz, 0.0, -xn * iz,  //
          0.0, iz, -yn * iz;
      Eigen::Matrix<double, 2, 3> J = Eigen::Vector2d(cam.fx, cam.fy).asDiagonal() * D * dn * cam.R;
      const Vec2 res = pred - obs;
      JtJ.noalias() += J.transpose() * J;
      Jtr.noalias() += J.transpose() * res;
    }
    const Eigen::Vector3d step = JtJ.ldlt().solve(Jtr);
    if (!step.allFinite()) break;
    X -= step;
    if (step.norm() < 1e-12) break;
  }
  if (!(left.to_camera(X).z() > 1e-3) || !(right.to_camera(X).z() > 1e-3)) {
    return fail(TriangulationStatus::behind_camera);
  }
  t.p1 = X;
  return t;
}

Triangulation triangulate(const StereoModel& m, const Vec2& lo, const Vec2& ro) {
  switch (m.method) {
    case ModelMethod::dlt:
      return triangulate_linear(m.H_left, m.H_right, apply_correction(m.correction_left, lo),
                                apply_correction(m.correction_right, ro));
    case ModelMethod::sdlt:
      return triangulate_sdlt(m.H, apply_correction(m.correction_left, lo), apply_correction(m.correction_right, ro));
    case ModelMethod::affine:
      return triangulate_affine(m.H_left, m.H_right, apply_correction(m.correction_left, lo),
                                apply_correction(m.correction_right, ro));
    case ModelMethod::refined:
      return triangulate_refined(m.left, m.right, lo, ro);
  }
  return fail(TriangulationStatus::invalid_input);
}

Vec2 undistort_observed(const StereoModel& m, CameraSide side, const Vec2& px) {
  if (m.method == ModelMethod::refined) return undistort_pixel(side == CameraSide::left ? m.left : m.right, px);
  return apply_correction(correction(m, side), px);
}

Vec2 distort_ideal(const StereoModel& m, CameraSide side, const Vec2& px) {
  if (m.method == ModelMethod::refined) return distort_pixel(side == CameraSide::left ? m.left : m.right, px);
  return apply_distortion(correction(m, side), px);
}

std::pair<Mat34, Mat34> projection_matrices(const StereoModel& m) {
  switch (m.method) {
    case ModelMethod::dlt:
    case ModelMethod::affine: return {m.H_left, m.H_right};
    case ModelMethod::refined: return {m.left.projection_matrix(), m.right.projection_matrix()};
    case ModelMethod::sdlt: return sdlt_camera_matrices(m.H);
  }
  return {Mat34::Zero(), Mat34::Zero()};
}

Eigen::Matrix3d fundamental_matrix(const StereoModel& m) {
  const auto [Pl, Pr] = projection_matrices(m);
  // Left camera centre: right null vector of P_l.
  Eigen::JacobiSVD<Mat34> svd(Pl, Eigen::ComputeFullV);
  const Eigen::Vector4d C = svd.matrixV().col(3);
  const Eigen::Vector3d e = Pr * C;
  Eigen::Matrix3d ex;
  ex << 0, -e.z(), e.y(),  //
      e.z(), 0, -e.x(),    //
      -e.y(), e.x(), 0;
  // Pseudo-inverse of the full-rank 3x4: P^T (P P^T)^-1.
  const Eigen::Matrix<double, 4, 3> pinv = Pl.transpose() * (Pl * Pl.transpose()).inverse();
  Eigen::Matrix3d F = ex * Pr * pinv;
  const double n = F.norm();
  return n > 0.0 ? Eigen::Matrix3d(F / n) : F;
}

std::optional<std::pair<Vec2, Vec2>> project_model(const StereoModel& m, const Vec3& p1) {
  switch (m.method) {
    case ModelMethod::refined: {
      auto l = project(m.left, p1);
      auto r = project(m.right, p1);
      if (!l || !r) return std::nullopt;
      return std::make_pair(*l, *r);
    }
    case ModelMethod::dlt: {
      if (!in_front(m.H_left, p1) || !in_front(m.H_right, p1)) return std::nullopt;
      const Eigen::Vector3d l = m.H_left * p1.homogeneous();
      const Eigen::Vector3d r = m.H_right * p1.homogeneous();
      return std::make_pair(apply_distortion(m.correction_left, l.hnormalized()),
                            apply_distortion(m.correction_right, r.hnormalized()));
    }
    case ModelMethod::affine: {
      // u = A X + b: every point projects, whatever its depth.
      const Vec2 l = (m.H_left * p1.homogeneous()).head<2>();
      const Vec2 r = (m.H_right * p1.homogeneous()).head<2>();
      return std::make_pair(apply_distortion(m.correction_left, l), apply_distortion(m.correction_right, r));
    }
    case ModelMethod::sdlt: {
      const auto [Pl, Pr] = projection_matrices(m);
      if (!in_front(Pl, p1) || !in_front(Pr, p1)) return std::nullopt;
      // eq. 3-32: x_l = H0 X / w_l, y = H1 X / (w_l + w_r), x_r = H3 X / w_r.
      const Eigen::Matrix<double, 5, 1> h = m.H * p1.homogeneous();
      const double y = h(1) / (h(2) + h(4));
      return std::make_pair(apply_distortion(m.correction_left, Vec2(h(0) / h(2), y)),
                            apply_distortion(m.correction_right, Vec2(h(3) / h(4), y)));
    }
  }
  return std::nullopt;
}

}  // namespace tdh::vision
