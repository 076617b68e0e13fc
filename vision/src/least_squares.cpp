#include "tdh/vision/least_squares.hpp"

#include <algorithm>
#include <cstdio>

namespace tdh::vision {

const char* to_string(LsStatus s) {
  switch (s) {
    case LsStatus::ok: return "ok";
    case LsStatus::too_few_points: return "too_few_points";
    case LsStatus::single_height: return "single_height";
    case LsStatus::collinear_points: return "collinear_points";
    case LsStatus::coplanar_points: return "coplanar_points";
    case LsStatus::ill_conditioned: return "ill_conditioned";
    case LsStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

Mat3 PointSpread::covariance() const {
  if (n_ == 0) return Mat3::Zero();
  const double n = static_cast<double>(n_);
  const Vec3 m = sum_ / n;
  Mat3 c = sum_outer_ / n - m * m.transpose();
  return 0.5 * (c + c.transpose());
}

Vec3 PointSpread::principal_spreads() const {
  Eigen::SelfAdjointEigenSolver<Mat3> es(covariance(), Eigen::EigenvaluesOnly);
  const Vec3 ev = es.eigenvalues();  // ascending
  return Vec3(std::sqrt(std::max(ev(2), 0.0)), std::sqrt(std::max(ev(1), 0.0)), std::sqrt(std::max(ev(0), 0.0)));
}

double PointSpread::spread_along(const Vec3& unit_dir) const {
  return std::sqrt(std::max(unit_dir.dot(covariance() * unit_dir), 0.0));
}

LsStatus PointSpread::check(const ExcitationLimits& lim, std::string* reason) const {
  const Vec3 s = principal_spreads();
  const double largest = s(0);
  auto say = [&](const char* text) {
    if (reason) *reason = text;
  };
  if (!(largest > 0.0)) {
    say("all calibration points are at one position: move the LED tool through the workspace");
    return LsStatus::collinear_points;
  }
  const double thin = lim.min_relative_spread * largest;
  // The height check comes first: it is the in-situ tool's typical failure
  // (a single LED lit, or only one LED detected), and it names the remedy.
  const Vec3 h = lim.height_axis.normalized();
  if (spread_along(h) < thin) {
    say("all calibration points share one height: add LEDs at other heights (light every LED of the tool)");
    return LsStatus::single_height;
  }
  if (s(1) < thin) {
    say("all calibration points lie on one line: move the tool sideways and radially, not only along one path");
    return LsStatus::collinear_points;
  }
  if (s(2) < thin) {
    say("all calibration points lie on one plane: a linear camera model needs a volume; spread the points in depth and height");
    return LsStatus::coplanar_points;
  }
  return LsStatus::ok;
}

namespace detail {

LsStatus solve_normal_equations(const Eigen::MatrixXd& ata_lower, const Eigen::VectorXd& atb, double min_rcond,
                                Eigen::VectorXd* theta, double* rcond, std::string* reason) {
  const Eigen::Index n = atb.size();
  Eigen::MatrixXd a = ata_lower.selfadjointView<Eigen::Lower>();
  // Column scaling D A D with D = diag(A)^-1/2 (Jacobi preconditioning), so
  // that columns in pixels*metres and columns of ones compare fairly.
  Eigen::VectorXd d(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(a(i, i) > 0.0)) {
      *rcond = 0.0;
      char buf[160];
      std::snprintf(buf, sizeof buf, "parameter %ld is never excited (its column of Phi is zero)",
                    static_cast<long>(i + 1));
      *reason = buf;
      return LsStatus::ill_conditioned;
    }
    d(i) = 1.0 / std::sqrt(a(i, i));
  }
  const Eigen::MatrixXd as = d.asDiagonal() * a * d.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(as, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues()(0), lmax = es.eigenvalues()(n - 1);
  *rcond = lmax > 0.0 ? std::max(lmin, 0.0) / lmax : 0.0;
  if (!(*rcond >= min_rcond)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the normal matrix is numerically singular (reciprocal condition %.3g < %.3g): the points do "
                  "not excite every parameter",
                  *rcond, min_rcond);
    *reason = buf;
    return LsStatus::ill_conditioned;
  }
  Eigen::LLT<Eigen::MatrixXd> llt(as);
  if (llt.info() != Eigen::Success) {
    *reason = "the normal matrix is not positive definite";
    return LsStatus::ill_conditioned;
  }
  *theta = d.asDiagonal() * llt.solve(d.asDiagonal() * atb);
  return LsStatus::ok;
}

}  // namespace detail
}  // namespace tdh::vision
