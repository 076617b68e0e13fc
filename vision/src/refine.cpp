#include "tdh/vision/refine.hpp"

#include "tdh/vision/select.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace tdh::vision {

namespace {

constexpr int kParams = 12;
using Vec12 = Eigen::Matrix<double, kParams, 1>;
using Mat12 = Eigen::Matrix<double, kParams, kParams>;

// Median of |r| of a 2-D Gaussian (Rayleigh) is sigma sqrt(2 ln 2).
constexpr double kRayleighMedian = 1.1774100225154747;

Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0, -v.z(), v.y(),  //
      v.z(), 0, -v.x(),   //
      -v.y(), v.x(), 0;
  return s;
}

PinholeCamera apply_step(const PinholeCamera& c, const Vec12& d, bool estimate_k2) {
  PinholeCamera n = c;
  n.fx += d(0);
  n.fy += d(1);
  n.cx += d(2);
  n.cy += d(3);
  n.dist.k1 += d(4);
  if (estimate_k2) n.dist.k2 += d(5);
  const Vec3 w = d.segment<3>(6);
  const double angle = w.norm();
  if (angle > 0.0) n.R = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() * c.R;
  n.t += d.segment<3>(9);
  return n;
}

// Cauchy loss rho(s) = c^2/2 log(1 + s/c^2) on the squared residual norm s,
// and its IRLS weight rho'(s) = 1 / (1 + s/c^2).
double cauchy_rho(double s, double c2) { return 0.5 * c2 * std::log1p(s / c2); }
double cauchy_weight(double s, double c2) { return 1.0 / (1.0 + s / c2); }

struct Residuals {
  std::vector<double> norm2;  // squared residual norm per point; < 0 when behind the camera
  bool all_in_front = true;
};

Residuals residuals(const PinholeCamera& cam, std::span<const Vec3> p1, std::span<const Vec2> obs) {
  Residuals r;
  r.norm2.resize(p1.size());
  for (std::size_t i = 0; i < p1.size(); ++i) {
    const auto pred = project(cam, p1[i]);
    if (!pred) {
      r.norm2[i] = -1.0;
      r.all_in_front = false;
      continue;
    }
    r.norm2[i] = (*pred - obs[i]).squaredNorm();
  }
  return r;
}

double robust_cost(const Residuals& r, double c2) {
  double cost = 0.0;
  for (double s : r.norm2) cost += s < 0.0 ? 1e30 : cauchy_rho(s, c2);
  return cost;
}

double scale_from(const Residuals& r, double floor_px) {
  std::vector<double> n;
  n.reserve(r.norm2.size());
  for (double s : r.norm2) {
    if (s >= 0.0) n.push_back(std::sqrt(s));
  }
  return std::max((n.empty() ? 0.0 : median_of(n)) / kRayleighMedian, floor_px);
}

}  // namespace

const char* to_string(RefineStatus s) {
  switch (s) {
    case RefineStatus::ok: return "ok";
    case RefineStatus::too_few_points: return "too_few_points";
    case RefineStatus::bad_initial_model: return "bad_initial_model";
    case RefineStatus::diverged: return "diverged";
  }
  return "unknown";
}

std::optional<PinholeCamera> decompose_projection(const Mat34& Pin) {
  Mat34 P = Pin;
  Mat3 M = P.leftCols<3>();
  const double det = M.determinant();
  if (!std::isfinite(det) || !(std::abs(det) > 1e-300)) return std::nullopt;
  // det M = det K det R with det K > 0 once K has a positive diagonal, so a
  // negative det M means P carries a negative scale: flip it (P ~ -P).
  if (det < 0.0) {
    P = -P;
    M = -M;
  }
  // RQ decomposition M = K R via the QR of (J M)^T, J the exchange matrix:
  // (J M)^T = Q U  =>  M = (J U^T J) (J Q^T), J U^T J upper triangular.
  Mat3 J;
  J << 0, 0, 1, 0, 1, 0, 1, 0, 0;
  Eigen::HouseholderQR<Mat3> qr((J * M).transpose());
  const Mat3 Q = qr.householderQ();
  const Mat3 U = qr.matrixQR().triangularView<Eigen::Upper>();
  Mat3 K = J * U.transpose() * J;
  Mat3 R = J * Q.transpose();
  // Positive diagonal of K: K D, D R with D = diag(sign K_ii) (D^2 = I).
  for (int i = 0; i < 3; ++i) {
    if (K(i, i) < 0.0) {
      K.col(i) *= -1.0;
      R.row(i) *= -1.0;
    }
  }
  if (R.determinant() < 0.0) return std::nullopt;  // cannot happen after the det M flip; kept for safety
  const Vec3 t = K.inverse() * P.col(3);
  K /= K(2, 2);
  PinholeCamera cam;
  cam.fx = K(0, 0);
  cam.fy = K(1, 1);
  cam.cx = K(0, 2);
  cam.cy = K(1, 2);
  cam.dist = {};
  cam.R = R;
  cam.t = t;
  if (!(cam.fx > 0.0 && cam.fy > 0.0) || !cam.R.allFinite() || !cam.t.allFinite()) return std::nullopt;
  return cam;
}

bool reprojection_jacobian(const PinholeCamera& cam, const Vec3& p1, Vec2* predicted, Jacobian2x12* Jout) {
  const Vec3 rp = cam.R * p1;
  const Vec3 pc = rp + cam.t;
  if (!(pc.z() > 1e-3)) return false;
  const double iz = 1.0 / pc.z();
  const double xn = pc.x() * iz, yn = pc.y() * iz;
  const double r2 = xn * xn + yn * yn;
  const double k1 = cam.dist.k1, k2 = cam.dist.k2;
  const double f = 1.0 + k1 * r2 + k2 * r2 * r2;
  const double df = k1 + 2.0 * k2 * r2;
  const double xd = xn * f, yd = yn * f;
  *predicted = Vec2(cam.fx * xd + cam.cx, cam.fy * yd + cam.cy);
  if (!Jout) return true;
  Jacobian2x12& J = *Jout;
  J.setZero();
  J(0, 0) = xd;
  J(1, 1) = yd;
  J(0, 2) = 1.0;
  J(1, 3) = 1.0;
  J(0, 4) = cam.fx * xn * r2;
  J(1, 4) = cam.fy * yn * r2;
  J(0, 5) = cam.fx * xn * r2 * r2;
  J(1, 5) = cam.fy * yn * r2 * r2;
  Eigen::Matrix2d D;
  D << f + 2.0 * xn * xn * df, 2.0 * xn * yn * df,  //
      2.0 * xn * yn * df, f + 2.0 * yn * yn * df;
  Eigen::Matrix<double, 2, 3> dn;
  dn << iz, 0.0, -xn * iz,  //
      0.0, iz, -yn * iz;
  const Eigen::Matrix<double, 2, 3> dpc = Eigen::Vector2d(cam.fx, cam.fy).asDiagonal() * D * dn;
  // pc = exp([w]x) R p1 + t: d pc / d w = -[R p1]x at w = 0; d pc / d t = I.
  J.block<2, 3>(0, 6) = -dpc * skew(rp);
  J.block<2, 3>(0, 9) = dpc;
  return true;
}

namespace {

// The joint problem: V cameras observing the same points, and optionally the
// arm sag shared by all of them (the LED positions are p1 + drop(u) dir,
// dir = d p1 / d drop, u the retraction of the sample).
struct SagTerms {
  int order = 0;  // 0: no sag parameter, 1: drop_per_m
  std::vector<Vec3> dir;
  std::vector<double> u;
};

struct JointOutcome {
  RefineStatus status = RefineStatus::too_few_points;
  std::string reason;
  std::vector<CameraRefinement> cams;
  Eigen::VectorXd sag;  // drop_per_m when order is 1
  double sag_sigma = 0.0;        // its standard error
  double sag_correlation = 0.0;  // its multiple correlation with the cameras' parameters
};

void sag_points(std::span<const Vec3> p1, const SagTerms& st, const Eigen::VectorXd& c, std::vector<Vec3>& out) {
  out.assign(p1.begin(), p1.end());
  if (st.order == 0) return;
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] += c(0) * st.u[i] * st.dir[i];
  }
}

JointOutcome refine_joint(const std::vector<PinholeCamera>& initial, std::span<const Vec3> p1,
                          const std::vector<std::span<const Vec2>>& obs, const SagTerms& st,
                          const RefineOptions& opt) {
  JointOutcome out;
  const std::size_t views = initial.size();
  const std::size_t n = p1.size();
  const int K = st.order;
  const Eigen::Index N = static_cast<Eigen::Index>(kParams * views) + K;
  out.cams.resize(views);
  for (std::size_t v = 0; v < views; ++v) {
    out.cams[v].camera = initial[v];
    out.cams[v].points = static_cast<long>(n);
  }
  if (n < 8) {
    out.reason = "at least 8 points are needed to refine 12 parameters";
    return out;
  }
  std::vector<PinholeCamera> cams = initial;
  Eigen::VectorXd sag = Eigen::VectorXd::Zero(K);
  std::vector<Vec3> pts;
  sag_points(p1, st, sag, pts);
  std::vector<Residuals> res(views);
  for (std::size_t v = 0; v < views; ++v) {
    res[v] = residuals(cams[v], pts, obs[v]);
    if (!res[v].all_in_front) {
      out.status = RefineStatus::bad_initial_model;
      out.reason = "the initial model puts calibration points behind the camera";
      return out;
    }
  }
  std::vector<double> scale(views), c2(views);
  for (std::size_t v = 0; v < views; ++v) scale[v] = scale_from(res[v], opt.min_scale_px);
  auto total_cost = [&](const std::vector<Residuals>& r) {
    double c = 0.0;
    for (std::size_t v = 0; v < views; ++v) c += robust_cost(r[v], c2[v]);
    return c;
  };
  Eigen::MatrixXd A(N, N);
  Eigen::VectorXd g(N);
  // Normal equations of the IRLS step, point by point: each residual
  // weighted by the Cauchy weight of its camera's scale.
  auto normal_equations = [&]() {
    A.setZero();
    g.setZero();
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t v = 0; v < views; ++v) {
        Vec2 pred;
        Jacobian2x12 J;
        if (!reprojection_jacobian(cams[v], pts[i], &pred, &J)) continue;
        if (!opt.estimate_k2) J.col(5).setZero();
        const Vec2 r = pred - obs[v][i];
        const double w = cauchy_weight(r.squaredNorm(), c2[v]);
        const auto b = static_cast<Eigen::Index>(kParams * v);
        A.block<kParams, kParams>(b, b).noalias() += w * J.transpose() * J;
        g.segment<kParams>(b).noalias() += w * J.transpose() * r;
        if (K > 0) {
          // d pred / d p1 = d pred / d t R (pc = R p1 + t).
          const Eigen::MatrixXd Jc = J.block<2, 3>(0, 9) * cams[v].R * st.dir[i] * st.u[i];
          const Eigen::Index s0 = N - K;
          A.block(b, s0, kParams, K).noalias() += w * J.transpose() * Jc;
          A.block(s0, s0, K, K).noalias() += w * Jc.transpose() * Jc;
          g.tail(K).noalias() += w * Jc.transpose() * r;
        }
      }
    }
    A.triangularView<Eigen::StrictlyLower>() = A.transpose();
    if (!opt.estimate_k2) {
      for (std::size_t v = 0; v < views; ++v) {
        A(static_cast<Eigen::Index>(kParams * v + 5), static_cast<Eigen::Index>(kParams * v + 5)) = 1.0;
      }
    }
  };
  int total_it = 0;
  for (int round = 0; round < opt.robust_rounds; ++round) {
    for (std::size_t v = 0; v < views; ++v) c2[v] = std::pow(opt.cauchy_c_sigmas * scale[v], 2);
    double cost = total_cost(res);
    double lambda = 1e-3;
    for (int it = 0; it < opt.max_iterations; ++it) {
      ++total_it;
      normal_equations();
      bool accepted = false;
      while (lambda < 1e12) {
        // Marquardt's damping on the diagonal: scale-invariant across the
        // parameters (pixels, dimensionless k, radians, metres).
        Eigen::MatrixXd Ad = A;
        Ad.diagonal() *= (1.0 + lambda);
        const Eigen::VectorXd step = -Ad.ldlt().solve(g);
        if (!step.allFinite()) break;
        std::vector<PinholeCamera> trial(views);
        for (std::size_t v = 0; v < views; ++v) {
          trial[v] = apply_step(cams[v], step.segment<kParams>(static_cast<Eigen::Index>(kParams * v)), opt.estimate_k2);
        }
        const Eigen::VectorXd trial_sag = sag + step.tail(K);
        std::vector<Vec3> trial_pts;
        sag_points(p1, st, trial_sag, trial_pts);
        std::vector<Residuals> tr(views);
        bool in_front = true;
        for (std::size_t v = 0; v < views; ++v) {
          tr[v] = residuals(trial[v], trial_pts, obs[v]);
          in_front = in_front && tr[v].all_in_front;
        }
        const double tc = in_front ? total_cost(tr) : 1e300;
        if (tc < cost) {
          const double gain = (cost - tc) / std::max(cost, 1e-300);
          cams = std::move(trial);
          sag = trial_sag;
          pts = std::move(trial_pts);
          res = std::move(tr);
          cost = tc;
          lambda = std::max(lambda / 10.0, 1e-12);
          accepted = true;
          if (gain < 1e-12) it = opt.max_iterations;  // converged
          break;
        }
        lambda *= 10.0;
      }
      if (!accepted) break;
    }
    for (std::size_t v = 0; v < views; ++v) scale[v] = scale_from(res[v], opt.min_scale_px);
  }
  out.sag = sag;
  if (K > 0) {
    // How well the data determine the arm term at the solution: its standard
    // error (Gauss-Newton covariance, scaled by the robust pixel scale) and
    // its multiple correlation with the cameras' parameters. A term the
    // cameras' pose can mimic (correlation near 1) is not measured by the
    // images, whatever it comes out as.
    for (std::size_t v = 0; v < views; ++v) c2[v] = std::pow(opt.cauchy_c_sigmas * scale[v], 2);
    normal_equations();
    double s2 = 0.0;
    for (std::size_t v = 0; v < views; ++v) s2 += scale[v] * scale[v] / static_cast<double>(views);
    const Eigen::MatrixXd cov = A.ldlt().solve(Eigen::MatrixXd::Identity(N, N));
    const Eigen::Index s0 = N - K;
    out.sag_sigma = std::sqrt(std::max(cov(s0, s0), 0.0) * s2);
    const double vif = A(s0, s0) * cov(s0, s0);
    out.sag_correlation = vif > 1.0 ? std::sqrt(1.0 - 1.0 / vif) : 0.0;
  }
  for (std::size_t v = 0; v < views; ++v) {
    CameraRefinement& cr = out.cams[v];
    cr.iterations = total_it;
    cr.scale_px = scale[v];
    const double lim2 = std::pow(opt.inlier_sigmas * scale[v], 2);
    double sum = 0.0;
    for (double q : res[v].norm2) {
      if (q >= 0.0 && q < lim2) {
        ++cr.inliers;
        sum += q;
      }
    }
    const PinholeCamera& cam = cams[v];
    if (!cam.R.allFinite() || !(cam.fx > 0.0) || !(cam.fy > 0.0)) {
      cr.status = RefineStatus::diverged;
      cr.reason = "the refinement left the physical range (non-positive focal length)";
      out.status = cr.status;
      out.reason = cr.reason;
      return out;
    }
    cr.rms_inlier_px = cr.inliers > 0 ? std::sqrt(sum / static_cast<double>(cr.inliers)) : 0.0;
    cr.camera = cam;
    cr.status = RefineStatus::ok;
  }
  out.status = RefineStatus::ok;
  return out;
}

}  // namespace

CameraRefinement refine_camera(const PinholeCamera& initial, std::span<const Vec3> p1,
                               std::span<const Vec2> obs, const RefineOptions& opt) {
  const std::size_t n = std::min(p1.size(), obs.size());
  JointOutcome j = refine_joint({initial}, p1.first(n), {obs.first(n)}, SagTerms{}, opt);
  CameraRefinement out = std::move(j.cams[0]);
  out.status = j.status;
  out.reason = j.reason;
  return out;
}

RefineResult refine_stereo(const StereoModel& dlt_model, std::span<const CalibrationSample> samples,
                           const RefineOptions& opt) {
  RefineResult out;
  const auto [p1, l, r] = split_samples(samples);
  const auto il = decompose_projection(dlt_model.H_left);
  const auto ir = decompose_projection(dlt_model.H_right);
  if (!il || !ir) {
    out.status = RefineStatus::bad_initial_model;
    out.reason = std::string(!il ? "left" : "right") + " camera: the DLT matrix has a singular left 3x3";
    return out;
  }
  // The arm sag is estimated when every sample says where the radial joint
  // was and the sweep moved it far enough to tell a sag from the cameras' pose.
  SagTerms st;
  std::optional<ArmSag> sag;
  if (opt.estimate_arm_sag && !samples.empty()) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    bool all = true;
    for (const auto& s : samples) {
      all = all && std::isfinite(s.d2_m);
      lo = std::min(lo, s.d2_m);
      hi = std::max(hi, s.d2_m);
    }
    if (!all) {
      out.arm_sag_note = "not estimated: some samples carry no d2";
    } else if (hi - lo < opt.arm_sag_min_span_m) {
      out.arm_sag_note = "not estimated: the sweep moved d2 less than " + std::to_string(opt.arm_sag_min_span_m) + " m";
    } else {
      sag = ArmSag{};
      sag->reference_d2_m = std::isfinite(opt.arm_sag_reference_d2_m) ? opt.arm_sag_reference_d2_m : hi;
      st.order = 1;
      st.dir.reserve(samples.size());
      st.u.reserve(samples.size());
      for (const auto& s : samples) {
        // base_to_torso is affine: the image of a unit drop is a fixed vector.
        st.dir.push_back(base_to_torso(s.theta1_rad, s.p0 - Vec3::UnitZ()) - base_to_torso(s.theta1_rad, s.p0));
        st.u.push_back(sag->reference_d2_m - s.d2_m);
      }
    }
  }
  JointOutcome j = refine_joint({*il, *ir}, p1, {l, r}, st, opt);
  out.left = std::move(j.cams[0]);
  out.right = std::move(j.cams[1]);
  if (j.status != RefineStatus::ok) {
    out.status = j.status;
    out.reason = j.reason;
    return out;
  }
  StereoModel& m = out.model;
  m.method = ModelMethod::refined;
  m.image = dlt_model.image;
  m.left = out.left.camera;
  m.right = out.right.camera;
  if (sag) {
    sag->drop_per_m = j.sag(0);
    m.arm_sag = sag;
    out.arm_sag_sigma_per_m = j.sag_sigma;
    out.arm_sag_correlation = j.sag_correlation;
  }
  m.figures.samples = static_cast<long>(samples.size());
  // A sample is kept when both of its detections are inliers.
  const double ll = std::pow(opt.inlier_sigmas * out.left.scale_px, 2);
  const double lr = std::pow(opt.inlier_sigmas * out.right.scale_px, 2);
  double sum = 0.0;
  long kept = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Vec3 q = base_to_torso(samples[i].theta1_rad, reference_position(samples[i], m.arm_sag));
    const auto pl = project(m.left, q);
    const auto pr = project(m.right, q);
    if (!pl || !pr) continue;
    const double sl = (*pl - l[i]).squaredNorm(), sr = (*pr - r[i]).squaredNorm();
    if (sl < ll && sr < lr) {
      ++kept;
      sum += sl + sr;
    }
  }
  m.figures.inliers = kept;
  m.figures.rms_reproj_px = kept > 0 ? std::sqrt(sum / (2.0 * static_cast<double>(kept))) : 0.0;
  out.status = RefineStatus::ok;
  return out;
}

RefineResult refine_stereo(std::span<const CalibrationSample> samples, ImageSize image, const RefineOptions& opt) {
  const CalibrationResult dlt = calibrate_dlt(samples, image);
  if (!dlt.ok()) {
    RefineResult out;
    out.status = dlt.status == LsStatus::too_few_points ? RefineStatus::too_few_points : RefineStatus::bad_initial_model;
    out.reason = "initial DLT: " + dlt.reason;
    return out;
  }
  return refine_stereo(dlt.model, samples, opt);
}

}  // namespace tdh::vision
