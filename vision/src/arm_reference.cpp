#include "tdh/vision/arm_reference.hpp"

#include "tdh/vision/evaluation.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <tuple>

namespace tdh::vision {

namespace {

struct Structure {
  int order;
  int lean;  // 0: none, 1: a constant lean, 2: a lean linear in (u, v)
};

// The design of one point: terms of (u, v), and h (h u, h v) for the lean.
int lean_unknowns(int lean) { return lean == 0 ? 0 : lean == 1 ? 2 : 6; }
int unknowns(const Structure& s) { return 3 * ArmPolynomial::terms(s.order) + lean_unknowns(s.lean); }

// Least squares of the residuals (survey - FK in the torso's frame) over the
// points whose pose index is not `skip`; nullopt when rank deficient.
std::optional<ArmPolynomial> solve_structure(const std::vector<Vec3>& resid, const std::vector<double>& u,
                                             const std::vector<double>& v, const std::vector<double>& h,
                                             const std::vector<int>& pose, int skip, const Structure& st,
                                             const ArmPolynomial& frame) {
  const int nt = ArmPolynomial::terms(st.order);
  const int nu = unknowns(st);
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < resid.size(); ++i) {
    if (pose[i] != skip) rows.push_back(i);
  }
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(3 * rows.size()), nu);
  Eigen::VectorXd b(static_cast<Eigen::Index>(3 * rows.size()));
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const std::size_t i = rows[r];
    const double t[6] = {1.0, u[i], v[i], u[i] * u[i], u[i] * v[i], v[i] * v[i]};
    for (int c = 0; c < 3; ++c) {
      const auto row = static_cast<Eigen::Index>(3 * r + static_cast<std::size_t>(c));
      for (int k = 0; k < nt; ++k) A(row, 3 * k + c) = t[k];
      if (st.lean >= 1 && c < 2) A(row, 3 * nt + c) = h[i];
      if (st.lean == 2 && c < 2) {
        A(row, 3 * nt + 2 + c) = h[i] * u[i];
        A(row, 3 * nt + 4 + c) = h[i] * v[i];
      }
      b(row) = resid[i](c);
    }
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
  qr.setThreshold(1e-9);
  if (qr.rank() < nu) return std::nullopt;
  const Eigen::VectorXd x = qr.solve(b);
  ArmPolynomial p = frame;
  p.order = st.order;
  p.coeffs.assign(static_cast<std::size_t>(nt), Vec3::Zero());
  for (int k = 0; k < nt; ++k) p.coeffs[static_cast<std::size_t>(k)] = x.segment<3>(3 * k);
  p.lean_per_m = st.lean >= 1 ? Vec2(x(3 * nt), x(3 * nt + 1)) : Vec2::Zero();
  p.lean_u_per_m = st.lean == 2 ? Vec2(x(3 * nt + 2), x(3 * nt + 3)) : Vec2::Zero();
  p.lean_v_per_m = st.lean == 2 ? Vec2(x(3 * nt + 4), x(3 * nt + 5)) : Vec2::Zero();
  return p;
}

// The residual in the torso's frame (the inverse of error_m's turn).
Vec3 torso_aligned(double theta1, const Vec3& e0) {
  const double c = std::cos(theta1), s = std::sin(theta1);
  return {c * e0.x() + s * e0.y(), -s * e0.x() + c * e0.y(), e0.z()};
}

}  // namespace

ReferenceFit fit_arm_polynomial(std::span<const ReferencePoint> pts, const TdhGeometry& geom,
                                const ReferenceFitOptions& opt) {
  ReferenceFit out;
  out.points = static_cast<long>(pts.size());
  // Poses: points with the same joints (to 0.1 mm / 0.1 mrad) are one pose.
  std::map<std::tuple<long, long, long>, int> ids;
  std::vector<int> pose;
  for (const auto& p : pts) {
    const auto key = std::make_tuple(std::lround(p.joints.theta1_rad * 1e4), std::lround(p.joints.d2_m * 1e4),
                                     std::lround(p.joints.theta3_rad * 1e4));
    auto it = ids.find(key);
    if (it == ids.end()) it = ids.emplace(key, static_cast<int>(ids.size())).first;
    pose.push_back(it->second);
  }
  out.poses = static_cast<int>(ids.size());
  if (out.poses < opt.min_poses) {
    out.reason = std::to_string(out.poses) + " reference poses (" + std::to_string(pts.size()) +
                 " points); at least " + std::to_string(opt.min_poses) +
                 " poses are needed to fit the arm error and test it";
    return out;
  }
  double d2_lo = 1e9, d2_hi = -1e9, la_lo = 1e9, la_hi = -1e9;
  std::vector<double> lateral;
  for (const auto& p : pts) {
    lateral.push_back(lateral_reach_m(p.joints.theta1_rad, forward(geom, p.joints)));
    d2_lo = std::min(d2_lo, p.joints.d2_m);
    d2_hi = std::max(d2_hi, p.joints.d2_m);
    la_lo = std::min(la_lo, lateral.back());
    la_hi = std::max(la_hi, lateral.back());
  }
  ArmPolynomial frame;
  frame.d2_mid_m = 0.5 * (d2_lo + d2_hi);
  frame.d2_half_m = std::max(0.5 * (d2_hi - d2_lo), 1e-3);
  frame.lateral_mid_m = 0.5 * (la_lo + la_hi);
  frame.lateral_half_m = std::max(0.5 * (la_hi - la_lo), 1e-3);
  std::vector<Vec3> resid;
  std::vector<double> u, v, h;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto& p = pts[i];
    const Vec3 fk = forward(geom, p.joints) + Vec3(0.0, 0.0, p.led_height_m);
    resid.push_back(torso_aligned(p.joints.theta1_rad, p.surveyed_p0 - fk));
    u.push_back((p.joints.d2_m - frame.d2_mid_m) / frame.d2_half_m);
    v.push_back((lateral[i] - frame.lateral_mid_m) / frame.lateral_half_m);
    h.push_back(p.led_height_m);
  }
  // The poses must span the sector in both joints: the condition number of
  // the per-pose design (1, u, v).
  {
    Eigen::MatrixXd D(out.poses, 3);
    std::vector<char> seen(static_cast<std::size_t>(out.poses), 0);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const auto k = static_cast<std::size_t>(pose[i]);
      if (seen[k]) continue;
      seen[k] = 1;
      D.row(static_cast<Eigen::Index>(k)) << 1.0, u[i], v[i];
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(D);
    const auto sv = svd.singularValues();
    const double cond = sv(2) > 0.0 ? sv(0) / sv(2) : std::numeric_limits<double>::infinity();
    if (!(cond < opt.max_condition)) {
      char b[256];
      std::snprintf(b, sizeof b,
                    "the %d reference poses do not constrain the arm-error polynomial (d2 spans %.3f m, the arm's "
                    "sideways reach %.3f m, condition %.3g, limit %.0f): spread them over the sweep's sector in "
                    "both joints",
                    out.poses, d2_hi - d2_lo, la_hi - la_lo, cond, opt.max_condition);
      out.reason = b;
      return out;
    }
  }
  // Structures, simplest first; leave-one-pose-out picks among them and a
  // richer one must predict better by 10 % to be taken.
  std::vector<Structure> structures;
  for (int order = 0; order <= opt.max_order; ++order) {
    structures.push_back({order, 0});
    if (opt.try_lean) {
      structures.push_back({order, 1});
      structures.push_back({order, 2});
    }
  }
  double best_cv = std::numeric_limits<double>::infinity();
  std::optional<Structure> best;
  for (const auto& st : structures) {
    // Each left-out pose must leave enough poses for the terms.
    if (out.poses - 1 < ArmPolynomial::terms(st.order) + (st.lean == 2 ? 3 : 0) + 1) continue;
    double sum = 0.0;
    long cnt = 0;
    bool ok = true;
    for (int k = 0; k < out.poses && ok; ++k) {
      const auto p = solve_structure(resid, u, v, h, pose, k, st, frame);
      if (!p) {
        ok = false;
        break;
      }
      for (std::size_t i = 0; i < pts.size(); ++i) {
        if (pose[i] != k) continue;
        const Vec3 pred = torso_aligned(pts[i].joints.theta1_rad,
                                        p->error_m(pts[i].joints.theta1_rad, pts[i].joints.d2_m, lateral[i], h[i]));
        sum += (resid[i] - pred).squaredNorm();
        ++cnt;
      }
    }
    if (!ok || cnt == 0) continue;
    const double cv = std::sqrt(sum / static_cast<double>(cnt));
    if (!best || cv < 0.9 * best_cv) {
      best_cv = cv;
      best = st;
    }
  }
  if (!best) {
    out.reason = "no arm-error polynomial can be fitted to the " + std::to_string(out.poses) + " reference poses";
    return out;
  }
  auto p = solve_structure(resid, u, v, h, pose, -1, *best, frame);
  if (!p) {
    out.reason = "the arm-error polynomial is rank deficient at the reference poses";
    return out;
  }
  double sum = 0.0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Vec3 pred =
        torso_aligned(pts[i].joints.theta1_rad, p->error_m(pts[i].joints.theta1_rad, pts[i].joints.d2_m, lateral[i], h[i]));
    sum += (resid[i] - pred).squaredNorm();
  }
  out.fit_rms_m = std::sqrt(sum / static_cast<double>(pts.size()));
  out.lopo_rms_m = best_cv;
  p->poses = out.poses;
  p->points = out.points;
  p->fit_rms_m = out.fit_rms_m;
  out.poly = *p;
  out.ok = true;
  return out;
}

std::vector<CalibrationSample> apply_arm_correction(std::span<const CalibrationSample> samples,
                                                    const ArmPolynomial& poly) {
  std::vector<CalibrationSample> out(samples.begin(), samples.end());
  for (auto& s : out) {
    if (std::isfinite(s.d2_m)) s.p0 += poly.error_at(s);
  }
  return out;
}

IkResult inverse_compensated(const TdhGeometry& geom, const ArmPolynomial& poly, const Vec2& target, double theta3) {
  IkResult r = inverse(geom, target, theta3);
  for (int it = 0; it < 4 && r.ok(); ++it) {
    const Vec3 e = poly.error_m(r.joints.theta1_rad, r.joints.d2_m,
                                lateral_reach_m(r.joints.theta1_rad, forward(geom, r.joints)), 0.0);
    const IkResult next = inverse(geom, target - e.head<2>(), theta3);
    if (!next.ok()) return next;
    r = next;
  }
  return r;
}

ReferenceAccuracy reference_accuracy(const StereoModel& model, std::span<const ReferencePoint> pts,
                                     const ReferenceBound& bound) {
  // Each point, and each with one of its four pixel coordinates moved by
  // kStep: the finite differences give the triangulation's Jacobian there.
  constexpr double kStep = 0.5;  // px
  std::vector<CalibrationSample> s;
  s.reserve(5 * pts.size());
  for (const auto& p : pts) {
    CalibrationSample c;
    c.p0 = p.surveyed_p0;
    c.theta1_rad = p.joints.theta1_rad;
    c.left_px = p.left_px;
    c.right_px = p.right_px;
    s.push_back(c);
    for (int k = 0; k < 4; ++k) {
      CalibrationSample d = c;
      (k < 2 ? d.left_px : d.right_px)(k % 2) += kStep;
      s.push_back(d);
    }
  }
  // The pixel noise per coordinate: the fit's reprojection RMS is of the
  // 2-D residual of an image point.
  const double sigma_px = std::max(model.figures.rms_reproj_px / std::sqrt(2.0), 0.1);
  ReferenceAccuracy a;
  const auto e = triangulate_samples(model, s);
  double sum = 0.0, sum2 = 0.0;
  std::vector<double> sigma(pts.size(), 0.0), z;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const PositionError& at = e[5 * i];
    if (!at.ok()) continue;
    ++a.n;
    sum += at.ed_m;
    sum2 += at.ed_m * at.ed_m;
    if (at.ed_m > a.max_m) {
      a.max_m = at.ed_m;
      a.worst_line = pts[i].line;
    }
    // The disagreement's standard deviation along its own direction.
    const Vec3 dir = at.ed_m > 0.0 ? Vec3(at.error_m / at.ed_m) : Vec3(0.0, 0.0, 1.0);
    double var = bound.survey_sigma_m * bound.survey_sigma_m;
    for (int k = 0; k < 4; ++k) {
      const PositionError& moved = e[5 * i + 1 + static_cast<std::size_t>(k)];
      if (!moved.ok()) continue;
      const double along = dir.dot(moved.estimate_p0 - at.estimate_p0) / kStep * sigma_px;
      var += along * along;
    }
    sigma[i] = std::sqrt(var);
    z.push_back(at.ed_m / sigma[i]);
  }
  // A model that is itself a little off (a linear model on a lens with
  // distortion, an arm error the polynomial leaves) raises every point's
  // disagreement, not one: the bound grows with the points' median, so a
  // typo is a point far beyond the others as well as beyond the noise.
  double scale = bound.sigmas;
  if (!z.empty()) {
    const auto mid = z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2);
    std::nth_element(z.begin(), mid, z.end());
    a.median_sigmas = *mid;
    scale = std::max(scale, bound.median_multiple * a.median_sigmas);
  }
  double worst_ratio = 0.0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const PositionError& at = e[5 * i];
    if (!at.ok()) continue;
    const double allowance = std::max(bound.floor_m, scale * sigma[i]);
    if (at.ed_m / allowance > worst_ratio) {
      worst_ratio = at.ed_m / allowance;
      a.refused_line = pts[i].line;
      a.refused_error_m = at.ed_m;
      a.refused_allowance_m = allowance;
      a.refused_sigma_m = sigma[i];
      a.refused_sigmas = scale;
    }
  }
  a.refused = worst_ratio > 1.0;
  if (a.n > 0) {
    a.mae_m = sum / static_cast<double>(a.n);
    a.rms_m = std::sqrt(sum2 / static_cast<double>(a.n));
  }
  return a;
}

}  // namespace tdh::vision
