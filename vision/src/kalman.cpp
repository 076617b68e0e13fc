#include "tdh/vision/kalman.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace tdh::vision {

const char* to_string(FilterUpdate u) {
  switch (u) {
    case FilterUpdate::initialised: return "initialised";
    case FilterUpdate::accepted: return "accepted";
    case FilterUpdate::rejected_outlier: return "rejected outlier";
    case FilterUpdate::reinitialised: return "reinitialised";
    case FilterUpdate::rejected_time: return "rejected time";
  }
  return "unknown";
}

GrabPointFilter::GrabPointFilter(GrabFilterConfig cfg) : cfg_(cfg) {}

void GrabPointFilter::reset() {
  initialised_ = false;
  diag_.consecutive_outliers = 0;
}

void GrabPointFilter::initialise(double time_s, const Vec2& z) {
  x_ << z.x(), z.y(), 0.0, 0.0;
  P_.setZero();
  const double r = cfg_.meas_sigma_m * cfg_.meas_sigma_m;
  const double v = cfg_.initial_vel_sigma_mps * cfg_.initial_vel_sigma_mps;
  P_.diagonal() << r, r, v, v;
  time_s_ = time_s;
  last_accept_s_ = time_s;
  initialised_ = true;
  diag_.consecutive_outliers = 0;
}

// Discrete white-noise-acceleration model: F = [I dt I; 0 I],
// Q = q [dt^4/4 I, dt^3/2 I; dt^3/2 I, dt^2 I] with q = sigma_a^2.
void GrabPointFilter::propagate(double dt_s, Vec4& x, Mat4x4& P) const {
  if (dt_s <= 0.0) return;
  Mat4x4 F = Mat4x4::Identity();
  F(0, 2) = F(1, 3) = dt_s;
  const double q = cfg_.accel_sigma_mps2 * cfg_.accel_sigma_mps2;
  const double dt2 = dt_s * dt_s;
  Mat4x4 Q = Mat4x4::Zero();
  Q(0, 0) = Q(1, 1) = q * dt2 * dt2 / 4.0;
  Q(0, 2) = Q(2, 0) = Q(1, 3) = Q(3, 1) = q * dt2 * dt_s / 2.0;
  Q(2, 2) = Q(3, 3) = q * dt2;
  x = F * x;
  P = F * P * F.transpose() + Q;
}

FilterUpdate GrabPointFilter::update(double time_s, const Vec2& z) {
  diag_.last_raw_m = z;
  diag_.last_raw_time_s = time_s;
  auto done = [this](FilterUpdate u) {
    diag_.last_update = u;
    return u;
  };
  if (!std::isfinite(time_s) || !z.allFinite() || (initialised_ && time_s < time_s_)) {
    ++diag_.rejected;
    return done(FilterUpdate::rejected_time);
  }
  if (!initialised_ || time_s - last_accept_s_ > cfg_.max_gap_s) {
    initialise(time_s, z);
    ++diag_.accepted;
    diag_.last_mahalanobis2 = 0.0;
    return done(FilterUpdate::initialised);
  }
  Vec4 x = x_;
  Mat4x4 P = P_;
  propagate(time_s - time_s_, x, P);
  // H = [I 0]: the innovation and its covariance.
  const Vec2 innov = z - x.head<2>();
  const Eigen::Matrix2d S = P.topLeftCorner<2, 2>() + Eigen::Matrix2d::Identity() * cfg_.meas_sigma_m * cfg_.meas_sigma_m;
  const Eigen::Matrix2d S_inv = S.inverse();
  const double d2 = innov.dot(S_inv * innov);
  diag_.last_mahalanobis2 = d2;
  if (d2 > cfg_.gate_chi2) {
    ++diag_.rejected;
    if (++diag_.consecutive_outliers >= cfg_.max_consecutive_outliers) {
      initialise(time_s, z);
      ++diag_.reinitialisations;
      return done(FilterUpdate::reinitialised);
    }
    // Keep the prediction: the state advances in time without the measurement.
    x_ = x;
    P_ = P;
    time_s_ = time_s;
    return done(FilterUpdate::rejected_outlier);
  }
  const Eigen::Matrix<double, 4, 2> K = P.leftCols<2>() * S_inv;
  x += K * innov;
  // Joseph form keeps P symmetric and positive definite in finite precision.
  Eigen::Matrix<double, 2, 4> H = Eigen::Matrix<double, 2, 4>::Zero();
  H(0, 0) = H(1, 1) = 1.0;
  const Mat4x4 IKH = Mat4x4::Identity() - K * H;
  P = IKH * P * IKH.transpose() +
      K * (Eigen::Matrix2d::Identity() * cfg_.meas_sigma_m * cfg_.meas_sigma_m) * K.transpose();
  x_ = x;
  P_ = P;
  time_s_ = time_s;
  last_accept_s_ = time_s;
  diag_.consecutive_outliers = 0;
  ++diag_.accepted;
  return done(FilterUpdate::accepted);
}

std::optional<GrabEstimate> GrabPointFilter::predict(double time_s) const {
  if (!initialised_ || !std::isfinite(time_s) || time_s - last_accept_s_ > cfg_.max_gap_s) return std::nullopt;
  Vec4 x = x_;
  Mat4x4 P = P_;
  const double horizon = std::clamp(time_s - time_s_, 0.0, cfg_.max_prediction_s);
  propagate(horizon, x, P);
  GrabEstimate e;
  e.position_m = x.head<2>();
  e.velocity_mps = x.tail<2>();
  e.position_cov_m2 = P.topLeftCorner<2, 2>();
  e.time_s = time_s_ + horizon;
  return e;
}

}  // namespace tdh::vision
