#include "tdh/vision/geometry.hpp"

#include <Eigen/Eigenvalues>

#include <cmath>

namespace tdh::vision {

const char* to_string(LineFitStatus s) {
  switch (s) {
    case LineFitStatus::ok: return "ok";
    case LineFitStatus::too_few_points: return "too_few_points";
    case LineFitStatus::degenerate: return "degenerate";
    case LineFitStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

const char* to_string(PlaneIntersectionStatus s) {
  switch (s) {
    case PlaneIntersectionStatus::ok: return "ok";
    case PlaneIntersectionStatus::parallel: return "parallel";
    case PlaneIntersectionStatus::in_plane: return "in_plane";
    case PlaneIntersectionStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

LineFit fit_line(std::span<const Vec3> points, double min_extent_m) {
  LineFit f;
  f.n = static_cast<long>(points.size());
  if (points.size() < 2) return f;
  Vec3 c = Vec3::Zero();
  for (const auto& p : points) {
    if (!p.allFinite()) {
      f.status = LineFitStatus::invalid_input;
      return f;
    }
    c += p;
  }
  c /= static_cast<double>(points.size());
  // Scatter about the centroid (two passes: the one-pass moment form loses
  // digits when the points are far from the origin and close together).
  Mat3 s = Mat3::Zero();
  for (const auto& p : points) s.noalias() += (p - c) * (p - c).transpose();
  Eigen::SelfAdjointEigenSolver<Mat3> es(s);
  const Vec3 ev = es.eigenvalues();  // ascending
  const double n = static_cast<double>(points.size());
  if (!(std::sqrt(std::max(ev(2), 0.0) / n) > min_extent_m)) {
    f.status = LineFitStatus::degenerate;
    return f;
  }
  Vec3 d = es.eigenvectors().col(2).normalized();
  if (d.z() < 0.0) d = -d;
  f.point = c;
  f.direction = d;
  // Sum of squared orthogonal distances = trace(S) - largest eigenvalue.
  f.rms_residual_m = std::sqrt(std::max(ev(0) + ev(1), 0.0) / n);
  f.status = LineFitStatus::ok;
  return f;
}

PlaneIntersection intersect_plane_z(const Vec3& point, const Vec3& direction, double h0_m,
                                    const PlaneTolerance& tol) {
  PlaneIntersection r;
  const double len = direction.norm();
  if (!point.allFinite() || !direction.allFinite() || !std::isfinite(h0_m) || !(len > 0.0)) return r;
  const Vec3 d = direction / len;
  const double dist = h0_m - point.z();
  // Algorithm 4-1 Step 3 divides by (z1 - z2); when it vanishes the line is
  // parallel to the plane: in it (infinitely many solutions) or off it (none).
  if (std::abs(d.z()) < tol.min_sin_angle) {
    r.status = std::abs(dist) <= tol.distance_m ? PlaneIntersectionStatus::in_plane : PlaneIntersectionStatus::parallel;
    return r;
  }
  const double s = dist / d.z();
  r.point = point + s * d;
  r.point.z() = h0_m;  // exact on the plane, whatever the rounding of s
  r.status = PlaneIntersectionStatus::ok;
  return r;
}

PlaneIntersection intersect_plane_z_two_points(const Vec3& a, const Vec3& b, double h0_m, const PlaneTolerance& tol) {
  if ((a - b).norm() == 0.0) return PlaneIntersection{};
  return intersect_plane_z(b, a - b, h0_m, tol);
}

}  // namespace tdh::vision
