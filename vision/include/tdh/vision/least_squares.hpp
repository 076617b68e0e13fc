#pragma once
// Iterative least squares, thesis 3.3.3.
//
// The loss V(theta) = 1/2 sum (v(i) - phi(i)^T theta)^2 (eq. 3-16) is minimal
// where Phi^T Phi theta = Phi^T V (eq. 3-20); eq. 3-22 writes both sides as
// sums over the samples, so they can be accumulated one sample at a time and
// the samples thrown away: memory is O(1) in the number of samples. Two
// accumulators over disjoint sample sets add up to the accumulator over their
// union (operator+=), so a sweep can be split, merged or resumed.
//
// solve() checks the excitation condition (Phi^T Phi invertible, eq. 3-21)
// before inverting, and says why it refuses:
//   - fewer than the minimum number of points (6 for a DLT, eq. 3-13),
//   - a degenerate point set (one LED height, coplanar or collinear points),
//     checked on the first and second moments of the 3-D points, which the
//     accumulator tracks in O(1) memory as well (PointSpread),
//   - a numerically singular normal matrix, judged after column scaling.
#include "tdh/vision/frames.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <cstdint>
#include <string>

namespace tdh::vision {

enum class LsStatus : std::uint8_t {
  ok = 0,
  too_few_points,    // fewer points than the model has degrees of freedom
  single_height,     // every point at one height: the LEDs span no volume
  collinear_points,  // all points on one line
  coplanar_points,   // all points on one plane (a DLT needs a volume, not a plane)
  ill_conditioned,   // the normal matrix is numerically singular
  invalid_input,     // NaN or infinite values were accumulated
};
const char* to_string(LsStatus s);

// Thresholds of the excitation checks. Spreads are standard deviations of the
// 3-D points, relative to the largest one, so the checks do not depend on units.
struct ExcitationLimits {
  long min_points = 6;                     // eq. 3-13: N >= 6 for 11 unknowns
  double min_relative_spread = 1e-3;       // thinner than this (e.g. 0.5 mm over 0.5 m) is degenerate
  double min_reciprocal_condition = 1e-13; // of the column-scaled normal matrix (~ cond(Phi)^-2)
  // Direction of "height" in the frame the points are given in. Calibration
  // points are in the torso frame {1}, where z0 = -y1 for every theta1
  // (eq. 4-2), so the LED height lies along y1.
  Vec3 height_axis = Vec3(0.0, 1.0, 0.0);
};

// First and second moments of a 3-D point set, O(1) memory and mergeable.
class PointSpread {
 public:
  void add(const Vec3& p) {
    ++n_;
    sum_ += p;
    sum_outer_.noalias() += p * p.transpose();
  }
  PointSpread& operator+=(const PointSpread& o) {
    n_ += o.n_;
    sum_ += o.sum_;
    sum_outer_ += o.sum_outer_;
    return *this;
  }
  long count() const { return n_; }
  Vec3 mean() const { return n_ > 0 ? Vec3(sum_ / static_cast<double>(n_)) : Vec3::Zero(); }
  // Population covariance of the points.
  Mat3 covariance() const;
  // Standard deviations along the principal axes, largest first.
  Vec3 principal_spreads() const;
  // Standard deviation along a unit direction.
  double spread_along(const Vec3& unit_dir) const;

  // ok, or single_height / collinear_points / coplanar_points with the check
  // that failed; `reason` gets a sentence a technician can act on.
  LsStatus check(const ExcitationLimits& lim, std::string* reason) const;

 private:
  long n_ = 0;
  Vec3 sum_ = Vec3::Zero();
  Mat3 sum_outer_ = Mat3::Zero();
};

template <int N>
struct LsSolution {
  LsStatus status = LsStatus::too_few_points;
  std::string reason;                               // empty when ok
  Eigen::Matrix<double, N, 1> theta = Eigen::Matrix<double, N, 1>::Zero();
  double reciprocal_condition = 0.0;                // of the column-scaled normal matrix
  double rss = 0.0;                                 // residual sum of squares, sum (v - phi^T theta)^2
  long rows = 0;
  long points = 0;
  bool ok() const { return status == LsStatus::ok; }
  double rms() const { return rows > 0 ? std::sqrt(rss / static_cast<double>(rows)) : 0.0; }
};

namespace detail {
// Shared by every LsAccumulator<N>: column scaling, eigenvalue check, Cholesky.
// Returns the status and writes theta, rcond and the reason.
LsStatus solve_normal_equations(const Eigen::MatrixXd& ata_lower, const Eigen::VectorXd& atb, double min_rcond,
                                Eigen::VectorXd* theta, double* rcond, std::string* reason);
}  // namespace detail

// Accumulates Phi^T Phi, Phi^T V and V^T V over rows phi(i)^T theta = v(i)
// (eqs. 3-22, 3-29, 3-30, 3-36). Rows are buffered in a small fixed block and
// folded in with one symmetric rank-k update per block, which is several times
// faster than a rank-1 update per row; memory stays O(1) in the samples.
template <int N>
class LsAccumulator {
 public:
  using Row = Eigen::Matrix<double, N, 1>;
  static constexpr int kBlock = 64;

  void add_row(const Row& phi, double v) {
    block_.row(pending_) = phi.transpose();
    block_v_(pending_) = v;
    if (++pending_ == kBlock) flush();
    ++rows_;
  }
  // Every calibration point contributes its 3-D position once (whatever the
  // number of rows it gives), for the degeneracy checks.
  void add_point(const Vec3& p) { spread_.add(p); }

  // Adds sums formed elsewhere: sum phi phi^T (full or lower triangle), sum
  // phi v, sum v^2 over `rows` rows, and the points' spread. For callers that
  // exploit the block structure of their rows (calibration.hpp).
  void add_normal_equations(const Eigen::Matrix<double, N, N>& ata, const Row& atb, double btb, long rows,
                            const PointSpread& spread) {
    ata_.template triangularView<Eigen::Lower>() += ata;
    atb_ += atb;
    btb_ += btb;
    rows_ += rows;
    spread_ += spread;
  }

  LsAccumulator& operator+=(const LsAccumulator& o) {
    flush();
    LsAccumulator other = o;
    other.flush();
    ata_ += other.ata_;
    atb_ += other.atb_;
    btb_ += other.btb_;
    rows_ += other.rows_;
    spread_ += other.spread_;
    return *this;
  }

  long rows() const { return rows_; }
  long points() const { return spread_.count(); }
  const PointSpread& spread() const { return spread_; }

  // Phi^T Phi (full symmetric) and Phi^T V including buffered rows.
  Eigen::Matrix<double, N, N> normal_matrix() const {
    LsAccumulator c = *this;
    c.flush();
    Eigen::Matrix<double, N, N> full = c.ata_.template selfadjointView<Eigen::Lower>();
    return full;
  }
  Row normal_rhs() const {
    LsAccumulator c = *this;
    c.flush();
    return c.atb_;
  }

  // theta = (Phi^T Phi)^-1 Phi^T V (eq. 3-21) after the excitation checks.
  LsSolution<N> solve(const ExcitationLimits& lim = {}) const {
    LsAccumulator c = *this;
    c.flush();
    LsSolution<N> s;
    s.rows = rows_;
    s.points = spread_.count();
    if (!c.ata_.allFinite() || !c.atb_.allFinite() || !std::isfinite(c.btb_)) {
      s.status = LsStatus::invalid_input;
      s.reason = "the accumulated data contain NaN or infinite values";
      return s;
    }
    if (s.points < lim.min_points) {
      s.status = LsStatus::too_few_points;
      s.reason = "only " + std::to_string(s.points) + " calibration points; at least " +
                 std::to_string(lim.min_points) + " are needed";
      return s;
    }
    s.status = spread_.check(lim, &s.reason);
    if (s.status != LsStatus::ok) return s;
    Eigen::VectorXd theta;
    s.status = detail::solve_normal_equations(c.ata_, c.atb_, lim.min_reciprocal_condition, &theta,
                                              &s.reciprocal_condition, &s.reason);
    if (s.status != LsStatus::ok) return s;
    s.theta = theta;
    // V^T V - 2 theta^T Phi^T V + theta^T Phi^T Phi theta; clamp the rounding below zero.
    const Eigen::Matrix<double, N, N> full = c.ata_.template selfadjointView<Eigen::Lower>();
    s.rss = std::max(0.0, c.btb_ - 2.0 * s.theta.dot(c.atb_) + s.theta.dot(full * s.theta));
    return s;
  }

 private:
  void flush() {
    if (pending_ == 0) return;
    const auto blk = block_.topRows(pending_);
    ata_.template selfadjointView<Eigen::Lower>().rankUpdate(blk.transpose());
    atb_.noalias() += blk.transpose() * block_v_.head(pending_);
    btb_ += block_v_.head(pending_).squaredNorm();
    pending_ = 0;
  }

  Eigen::Matrix<double, N, N> ata_ = Eigen::Matrix<double, N, N>::Zero();  // lower triangle valid
  Row atb_ = Row::Zero();
  double btb_ = 0.0;
  long rows_ = 0;
  PointSpread spread_;
  Eigen::Matrix<double, kBlock, N> block_ = Eigen::Matrix<double, kBlock, N>::Zero();
  Eigen::Matrix<double, kBlock, 1> block_v_ = Eigen::Matrix<double, kBlock, 1>::Zero();
  int pending_ = 0;
};

}  // namespace tdh::vision
