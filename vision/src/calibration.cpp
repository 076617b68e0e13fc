#include "tdh/vision/calibration.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <cmath>
#include <vector>

namespace tdh::vision {

namespace {

PinholeCamera correction_camera(const DistortionCorrection& c) {
  PinholeCamera cam;
  cam.fx = c.fx;
  cam.fy = c.fy;
  cam.cx = c.cx;
  cam.cy = c.cy;
  cam.dist = c.dist;
  return cam;
}

// H from the 11 DLT parameters k = (alpha1..alpha11), alpha12 = 1 (eq. 3-7).
Mat34 dlt_matrix(const Eigen::Matrix<double, 11, 1>& k) {
  Mat34 h;
  h << k(0), k(1), k(2), k(3),  //
      k(4), k(5), k(6), k(7),   //
      k(8), k(9), k(10), 1.0;
  return h;
}

std::string prefixed(const char* who, const std::string& reason) { return std::string(who) + ": " + reason; }

}  // namespace

Vec2 apply_correction(const std::optional<DistortionCorrection>& c, const Vec2& observed_px) {
  if (!c) return observed_px;
  return undistort_pixel(correction_camera(*c), observed_px);
}

Vec2 apply_distortion(const std::optional<DistortionCorrection>& c, const Vec2& ideal_px) {
  if (!c) return ideal_px;
  return distort_pixel(correction_camera(*c), ideal_px);
}

void DltAccumulator::add_corrected(const Vec3& p1, const Vec2& px) {
  const double u = px.x(), v = px.y(), w = u * u + v * v;
  const Eigen::Vector4d X4 = p1.homogeneous();
  // Blocks of the outer products of the two rows of eq. 3-24 (see the header).
  m44_.noalias() += X4 * X4.transpose();
  mu_.noalias() += (u * X4) * p1.transpose();
  mv_.noalias() += (v * X4) * p1.transpose();
  mw_.noalias() += (w * p1) * p1.transpose();
  bu_ += u * X4;
  bv_ += v * X4;
  bw_ += w * p1;
  btb_ += w;
  spread_.add(p1);
}

DltAccumulator& DltAccumulator::operator+=(const DltAccumulator& o) {
  m44_ += o.m44_;
  mu_ += o.mu_;
  mv_ += o.mv_;
  mw_ += o.mw_;
  bu_ += o.bu_;
  bv_ += o.bv_;
  bw_ += o.bw_;
  btb_ += o.btb_;
  spread_ += o.spread_;
  return *this;
}

LsAccumulator<11> DltAccumulator::least_squares() const {
  Eigen::Matrix<double, 11, 11> a = Eigen::Matrix<double, 11, 11>::Zero();
  a.block<4, 4>(0, 0) = m44_;
  a.block<4, 4>(4, 4) = m44_;
  a.block<4, 3>(0, 8) = -mu_;
  a.block<4, 3>(4, 8) = -mv_;
  a.block<3, 3>(8, 8) = mw_;
  a.block<3, 4>(8, 0) = -mu_.transpose();
  a.block<3, 4>(8, 4) = -mv_.transpose();
  LsAccumulator<11>::Row b;
  b << bu_, bv_, -bw_;
  LsAccumulator<11> ls;
  ls.add_normal_equations(a, b, btb_, 2 * spread_.count(), spread_);
  return ls;
}

DltSolution DltAccumulator::solve(const ExcitationLimits& lim) const {
  const LsSolution<11> s = least_squares().solve(lim);  // eq. 3-29 / 3-30
  DltSolution out;
  out.status = s.status;
  out.reason = s.reason;
  out.points = s.points;
  if (!s.ok()) return out;
  out.H = dlt_matrix(s.theta);
  out.rms_algebraic_px = s.rms();
  return out;
}

AffineAccumulator DltAccumulator::affine() const {
  AffineAccumulator a(correction_);
  a.m44_ = m44_;
  a.bu_ = bu_;
  a.bv_ = bv_;
  a.btb_ = btb_;
  a.spread_ = spread_;
  return a;
}

AffineAccumulator& AffineAccumulator::operator+=(const AffineAccumulator& o) {
  m44_ += o.m44_;
  bu_ += o.bu_;
  bv_ += o.bv_;
  btb_ += o.btb_;
  spread_ += o.spread_;
  return *this;
}

LsAccumulator<8> AffineAccumulator::least_squares() const {
  Eigen::Matrix<double, 8, 8> a = Eigen::Matrix<double, 8, 8>::Zero();
  a.block<4, 4>(0, 0) = m44_;
  a.block<4, 4>(4, 4) = m44_;
  LsAccumulator<8>::Row b;
  b << bu_, bv_;
  LsAccumulator<8> ls;
  ls.add_normal_equations(a, b, btb_, 2 * spread_.count(), spread_);
  return ls;
}

AffineSolution AffineAccumulator::solve(const ExcitationLimits& lim) const {
  const LsSolution<8> s = least_squares().solve(lim);  // eq. 3-29 / 3-30 with 8 parameters
  AffineSolution out;
  out.status = s.status;
  out.reason = s.reason;
  out.points = s.points;
  if (!s.ok()) return out;
  out.H << s.theta(0), s.theta(1), s.theta(2), s.theta(3),  //
      s.theta(4), s.theta(5), s.theta(6), s.theta(7),       //
      0.0, 0.0, 0.0, 1.0;
  out.rms_px = s.rms();
  return out;
}

void SdltAccumulator::add_corrected(const Vec3& p1, const Vec2& l, const Vec2& r) {
  const double xl = l.x(), xr = r.x();
  const double y = 0.5 * (l.y() + r.y());  // the shared y of eq. 3-31
  const Eigen::Vector4d X4 = p1.homogeneous();
  // Blocks of the outer products of the three rows of eq. 3-33 (header).
  m44_.noalias() += X4 * X4.transpose();
  mxl_.noalias() += (xl * X4) * p1.transpose();
  my_.noalias() += (y * X4) * p1.transpose();
  mxr_.noalias() += (xr * X4) * p1.transpose();
  const Mat3 pp = p1 * p1.transpose();
  nxl_ += (xl * xl) * pp;
  ny_ += (y * y) * pp;
  nxr_ += (xr * xr) * pp;
  bxl_ += xl * X4;
  by_ += y * X4;
  bxr_ += xr * X4;
  cxl_ += (xl * xl) * p1;
  cy_ += (y * y) * p1;
  cxr_ += (xr * xr) * p1;
  btb_ += xl * xl + 4.0 * y * y + xr * xr;
  spread_.add(p1);
}

SdltAccumulator& SdltAccumulator::operator+=(const SdltAccumulator& o) {
  m44_ += o.m44_;
  mxl_ += o.mxl_;
  my_ += o.my_;
  mxr_ += o.mxr_;
  nxl_ += o.nxl_;
  ny_ += o.ny_;
  nxr_ += o.nxr_;
  bxl_ += o.bxl_;
  by_ += o.by_;
  bxr_ += o.bxr_;
  cxl_ += o.cxl_;
  cy_ += o.cy_;
  cxr_ += o.cxr_;
  btb_ += o.btb_;
  spread_ += o.spread_;
  return *this;
}

LsAccumulator<18> SdltAccumulator::least_squares() const {
  // Parameter blocks of k (eq. 3-34): P1 = phi1..4 (0), P2 = phi5..8 (4),
  // P3 = phi9..11 (8), P4 = phi12..15 (11), P5 = phi16..18 (15).
  // Rows (eq. 3-33): a = [X4, 0, -x_l X, 0, 0] = x_l; b = [0, X4, -y X, 0, -y X] = 2y;
  // c = [0, 0, 0, X4, -x_r X] = x_r.
  Eigen::Matrix<double, 18, 18> a = Eigen::Matrix<double, 18, 18>::Zero();
  a.block<4, 4>(0, 0) = m44_;
  a.block<4, 4>(4, 4) = m44_;
  a.block<4, 4>(11, 11) = m44_;
  a.block<4, 3>(0, 8) = -mxl_;
  a.block<4, 3>(4, 8) = -my_;
  a.block<4, 3>(4, 15) = -my_;
  a.block<4, 3>(11, 15) = -mxr_;
  a.block<3, 3>(8, 8) = nxl_ + ny_;
  a.block<3, 3>(8, 15) = ny_;
  a.block<3, 3>(15, 15) = ny_ + nxr_;
  // Mirror the upper blocks into the lower triangle.
  a.triangularView<Eigen::StrictlyLower>() = a.transpose();
  LsAccumulator<18>::Row b;
  b << bxl_, 2.0 * by_, -(cxl_ + 2.0 * cy_), bxr_, -(2.0 * cy_ + cxr_);
  LsAccumulator<18> ls;
  ls.add_normal_equations(a, b, btb_, 3 * spread_.count(), spread_);
  return ls;
}

SdltSolution SdltAccumulator::solve(const ExcitationLimits& lim) const {
  const LsSolution<18> s = least_squares().solve(lim);  // eq. 3-36
  SdltSolution out;
  out.status = s.status;
  out.reason = s.reason;
  out.points = s.points;
  if (!s.ok()) return out;
  const auto& k = s.theta;
  // eq. 3-32
  out.H << k(0), k(1), k(2), k(3),  //
      k(4), k(5), k(6), k(7),       //
      k(8), k(9), k(10), 1.0,       //
      k(11), k(12), k(13), k(14),   //
      k(15), k(16), k(17), 1.0;
  out.rms_algebraic_px = s.rms();
  return out;
}

void StereoCalibrationAccumulator::add(const CalibrationSample& s) {
  // Each pixel is corrected once (undistortion is iterative and dominates
  // the cost of an add) and shared by the DLT and the SDLT sums.
  const Vec3 p1 = torso_point(s);
  const Vec2 l = apply_correction(left_.correction(), s.left_px);
  const Vec2 r = apply_correction(right_.correction(), s.right_px);
  left_.add_corrected(p1, l);
  right_.add_corrected(p1, r);
  sdlt_.add_corrected(p1, l, r);
}

CalibrationResult solve_dlt(const DltAccumulator& left, const DltAccumulator& right, ImageSize image,
                            const ExcitationLimits& lim) {
  CalibrationResult r;
  const DltSolution l = left.solve(lim);
  if (!l.ok()) {
    r.status = l.status;
    r.reason = prefixed("left camera", l.reason);
    return r;
  }
  const DltSolution rr = right.solve(lim);
  if (!rr.ok()) {
    r.status = rr.status;
    r.reason = prefixed("right camera", rr.reason);
    return r;
  }
  r.status = LsStatus::ok;
  r.model.method = ModelMethod::dlt;
  r.model.image = image;
  r.model.H_left = l.H;
  r.model.H_right = rr.H;
  r.model.correction_left = left.correction();
  r.model.correction_right = right.correction();
  r.model.figures.samples = left.samples();
  return r;
}

CalibrationResult solve_sdlt(const SdltAccumulator& acc, std::optional<DistortionCorrection> left,
                             std::optional<DistortionCorrection> right, ImageSize image,
                             const ExcitationLimits& lim) {
  CalibrationResult r;
  const SdltSolution s = acc.solve(lim);
  if (!s.ok()) {
    r.status = s.status;
    r.reason = prefixed("sdlt", s.reason);
    return r;
  }
  r.status = LsStatus::ok;
  r.model.method = ModelMethod::sdlt;
  r.model.image = image;
  r.model.H = s.H;
  r.model.correction_left = std::move(left);
  r.model.correction_right = std::move(right);
  r.model.figures.samples = acc.samples();
  return r;
}

CalibrationResult solve_dlt(const StereoCalibrationAccumulator& acc, ImageSize image, const ExcitationLimits& lim) {
  return solve_dlt(acc.left(), acc.right(), image, lim);
}

CalibrationResult solve_sdlt(const StereoCalibrationAccumulator& acc, ImageSize image, const ExcitationLimits& lim) {
  return solve_sdlt(acc.sdlt(), acc.left().correction(), acc.right().correction(), image, lim);
}

CalibrationResult solve_affine(const AffineAccumulator& left, const AffineAccumulator& right, ImageSize image,
                               const ExcitationLimits& lim) {
  CalibrationResult r;
  const AffineSolution l = left.solve(lim);
  if (!l.ok()) {
    r.status = l.status;
    r.reason = prefixed("left camera", l.reason);
    return r;
  }
  const AffineSolution rr = right.solve(lim);
  if (!rr.ok()) {
    r.status = rr.status;
    r.reason = prefixed("right camera", rr.reason);
    return r;
  }
  // Two affine cameras viewing along one direction see the same projection
  // of every point up to an affine map: depth along it is lost.
  Eigen::Matrix<double, 4, 3> m;
  m << l.H.topLeftCorner<2, 3>(), rr.H.topLeftCorner<2, 3>();
  Eigen::JacobiSVD<Eigen::Matrix<double, 4, 3>> svd(m);
  const Vec3 sv = svd.singularValues();
  if (!(sv(2) > 1e-9 * sv(0))) {
    r.status = LsStatus::ill_conditioned;
    r.reason = "affine: the two cameras view along one direction, so no point can be triangulated";
    return r;
  }
  r.status = LsStatus::ok;
  r.model.method = ModelMethod::affine;
  r.model.image = image;
  r.model.H_left = l.H;
  r.model.H_right = rr.H;
  r.model.correction_left = left.correction();
  r.model.correction_right = right.correction();
  r.model.figures.samples = left.samples();
  return r;
}

CalibrationResult solve_affine(const StereoCalibrationAccumulator& acc, ImageSize image, const ExcitationLimits& lim) {
  return solve_affine(acc.left().affine(), acc.right().affine(), image, lim);
}

CalibrationResult calibrate_dlt(std::span<const CalibrationSample> samples, ImageSize image,
                                std::optional<DistortionCorrection> left, std::optional<DistortionCorrection> right,
                                const ExcitationLimits& lim) {
  DltAccumulator l(left), r(right);
  for (const auto& s : samples) {
    const Vec3 p1 = torso_point(s);
    l.add(p1, s.left_px);
    r.add(p1, s.right_px);
  }
  return solve_dlt(l, r, image, lim);
}

CalibrationResult calibrate_sdlt(std::span<const CalibrationSample> samples, ImageSize image,
                                 std::optional<DistortionCorrection> left, std::optional<DistortionCorrection> right,
                                 const ExcitationLimits& lim) {
  SdltAccumulator acc(left, right);
  for (const auto& s : samples) acc.add(torso_point(s), s.left_px, s.right_px);
  return solve_sdlt(acc, left, right, image, lim);
}

CalibrationResult calibrate_affine(std::span<const CalibrationSample> samples, ImageSize image,
                                   std::optional<DistortionCorrection> left, std::optional<DistortionCorrection> right,
                                   const ExcitationLimits& lim) {
  AffineAccumulator l(left), r(right);
  for (const auto& s : samples) {
    const Vec3 p1 = torso_point(s);
    l.add(p1, s.left_px);
    r.add(p1, s.right_px);
  }
  return solve_affine(l, r, image, lim);
}

DltSolution dlt_hartley(std::span<const Vec3> p1, std::span<const Vec2> observed_px,
                        const std::optional<DistortionCorrection>& correction, const ExcitationLimits& lim) {
  DltSolution out;
  const long n = static_cast<long>(std::min(p1.size(), observed_px.size()));
  out.points = n;
  if (n < lim.min_points) {
    out.status = LsStatus::too_few_points;
    out.reason = "only " + std::to_string(n) + " calibration points; at least " + std::to_string(lim.min_points) +
                 " are needed";
    return out;
  }
  // Pass 1: the similarity transforms (and the degeneracy checks, which are
  // the same as the inhomogeneous DLT's).
  PointSpread spread;
  Vec2 mean2 = Vec2::Zero();
  std::vector<Vec2> px(static_cast<std::size_t>(n));
  for (long i = 0; i < n; ++i) {
    px[static_cast<std::size_t>(i)] = apply_correction(correction, observed_px[static_cast<std::size_t>(i)]);
    if (!p1[static_cast<std::size_t>(i)].allFinite() || !px[static_cast<std::size_t>(i)].allFinite()) {
      out.status = LsStatus::invalid_input;
      out.reason = "sample " + std::to_string(i) + " has NaN or infinite values";
      return out;
    }
    spread.add(p1[static_cast<std::size_t>(i)]);
    mean2 += px[static_cast<std::size_t>(i)];
  }
  out.status = spread.check(lim, &out.reason);
  if (!out.ok()) return out;
  mean2 /= static_cast<double>(n);
  const Vec3 mean3 = spread.mean();
  double r2 = 0.0, r3 = 0.0;
  for (long i = 0; i < n; ++i) {
    r2 += (px[static_cast<std::size_t>(i)] - mean2).squaredNorm();
    r3 += (p1[static_cast<std::size_t>(i)] - mean3).squaredNorm();
  }
  const double s2 = std::sqrt(2.0) / std::sqrt(r2 / static_cast<double>(n));
  const double s3 = std::sqrt(3.0) / std::sqrt(r3 / static_cast<double>(n));
  // Pass 2: 12x12 normal matrix of the normalised homogeneous rows
  //   [X^T 0 -u X^T], [0 X^T -v X^T], X = (s3 (p - mean3), 1).
  Eigen::Matrix<double, 12, 12> ata = Eigen::Matrix<double, 12, 12>::Zero();
  for (long i = 0; i < n; ++i) {
    const Vec2 u = s2 * (px[static_cast<std::size_t>(i)] - mean2);
    Eigen::Vector4d X;
    X << s3 * (p1[static_cast<std::size_t>(i)] - mean3), 1.0;
    Eigen::Matrix<double, 12, 1> a, b;
    a << X, Eigen::Vector4d::Zero(), -u.x() * X;
    b << Eigen::Vector4d::Zero(), X, -u.y() * X;
    ata.selfadjointView<Eigen::Lower>().rankUpdate(a);
    ata.selfadjointView<Eigen::Lower>().rankUpdate(b);
  }
  const Eigen::Matrix<double, 12, 12> full = ata.selfadjointView<Eigen::Lower>();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> es(full);
  // The two smallest eigenvalues (squared singular values) tell whether the
  // null vector is unique.
  const double l0 = es.eigenvalues()(0), l1 = es.eigenvalues()(1), lmax = es.eigenvalues()(11);
  if (!(l1 > lim.min_reciprocal_condition * lmax) || !(l1 > l0)) {
    out.status = LsStatus::ill_conditioned;
    out.reason = "the homogeneous DLT has no unique null vector: the points do not excite every parameter";
    return out;
  }
  const Eigen::Matrix<double, 12, 1> h = es.eigenvectors().col(0);
  Mat34 hn;
  hn.row(0) = h.segment<4>(0).transpose();
  hn.row(1) = h.segment<4>(4).transpose();
  hn.row(2) = h.segment<4>(8).transpose();
  // Denormalise: H = T2^-1 Hn T3.
  Eigen::Matrix3d t2inv = Eigen::Matrix3d::Identity();
  t2inv(0, 0) = t2inv(1, 1) = 1.0 / s2;
  t2inv.block<2, 1>(0, 2) = mean2;
  Eigen::Matrix4d t3 = Eigen::Matrix4d::Identity();
  t3.topLeftCorner<3, 3>() *= s3;
  t3.block<3, 1>(0, 3) = -s3 * mean3;
  Mat34 H = t2inv * hn * t3;
  if (!(std::abs(H(2, 3)) > 1e-12 * H.norm())) {
    out.status = LsStatus::ill_conditioned;
    out.reason = "the torso origin lies on the camera's principal plane: H(2,3) = 1 cannot be imposed";
    return out;
  }
  out.H = H / H(2, 3);
  out.status = LsStatus::ok;
  out.reason.clear();
  out.rms_algebraic_px = std::sqrt(std::max(l0, 0.0) / (2.0 * static_cast<double>(n))) / s2;
  return out;
}

SampleArrays split_samples(std::span<const CalibrationSample> samples) {
  SampleArrays out;
  out.p1.reserve(samples.size());
  out.left_px.reserve(samples.size());
  out.right_px.reserve(samples.size());
  for (const auto& s : samples) {
    out.p1.push_back(torso_point(s));
    out.left_px.push_back(s.left_px);
    out.right_px.push_back(s.right_px);
  }
  return out;
}

CalibrationResult calibrate_dlt_hartley(std::span<const CalibrationSample> samples, ImageSize image,
                                        std::optional<DistortionCorrection> left,
                                        std::optional<DistortionCorrection> right, const ExcitationLimits& lim) {
  const auto [p1, l, r] = split_samples(samples);
  CalibrationResult out;
  const DltSolution sl = dlt_hartley(p1, l, left, lim);
  if (!sl.ok()) {
    out.status = sl.status;
    out.reason = prefixed("left camera", sl.reason);
    return out;
  }
  const DltSolution sr = dlt_hartley(p1, r, right, lim);
  if (!sr.ok()) {
    out.status = sr.status;
    out.reason = prefixed("right camera", sr.reason);
    return out;
  }
  out.status = LsStatus::ok;
  out.model.method = ModelMethod::dlt;
  out.model.image = image;
  out.model.H_left = sl.H;
  out.model.H_right = sr.H;
  out.model.correction_left = std::move(left);
  out.model.correction_right = std::move(right);
  out.model.figures.samples = static_cast<long>(samples.size());
  return out;
}

}  // namespace tdh::vision
