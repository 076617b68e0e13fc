#include "tdh/vision/stereo_consistency.hpp"

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace tdh::vision {

namespace {

constexpr int kRefineRadius = 2;  // search window at the finer levels, px

// Template radius at pyramid level l: the full-resolution patch, smaller at
// the coarser levels (but never under 3, a 7x7 template).
int template_radius(const StereoConsistencyConfig& cfg, int level) {
  return std::max(3, cfg.patch_radius_px - 2 * level);
}

// The field's least squares with a weak prior on the disparity term (zero
// when all matches have one disparity, so that the system stays solvable).
Eigen::Vector3d solve_field(Eigen::Matrix3d AtA, const Eigen::Vector3d& Atb) {
  AtA(2, 2) += 1e-6 * (1.0 + AtA(0, 0));
  return AtA.ldlt().solve(Atb);
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + static_cast<long>(mid)));
  return m;
}

// Sub-pixel offset of a peak from three samples (parabola through them),
// in [-0.5, 0.5]; 0 when the samples do not make a peak.
double parabola_offset(double before, double at, double after) {
  const double den = before - 2.0 * at + after;
  if (!(den < 0.0)) return 0.0;
  return std::clamp(0.5 * (before - after) / den, -0.5, 0.5);
}

struct Peak {
  bool found = false;
  int x = 0, y = 0;      // integer centre in the searched image
  double ncc = -1.0;
  double second = -1.0;  // best local maximum away from the peak
  Vec2 subpix{0.0, 0.0};
};

// Best NCC of template `tpl` (odd square) over the centres (x, y) of `img`
// with x in [x0, x1], |y - line(x)| <= half_width, where line interpolates
// `curve` (points sorted by x). Also the best other local maximum at least
// 3 px from the peak (Chebyshev), the measure of ambiguity.
Peak search_band(const cv::Mat& img, const cv::Mat& tpl, const std::vector<Vec2>& curve, double half_width) {
  Peak pk;
  const int r = tpl.cols / 2;
  const double cx0 = curve.front().x(), cx1 = curve.back().x();
  int x0 = static_cast<int>(std::floor(cx0)), x1 = static_cast<int>(std::ceil(cx1));
  double ymin = curve.front().y(), ymax = ymin;
  for (const Vec2& p : curve) {
    ymin = std::min(ymin, p.y());
    ymax = std::max(ymax, p.y());
  }
  int y0 = static_cast<int>(std::floor(ymin - half_width)), y1 = static_cast<int>(std::ceil(ymax + half_width));
  x0 = std::max(x0, r);
  y0 = std::max(y0, r);
  x1 = std::min(x1, img.cols - 1 - r);
  y1 = std::min(y1, img.rows - 1 - r);
  if (x1 - x0 < 2 || y1 - y0 < 2) return pk;
  const cv::Mat roi = img(cv::Rect(x0 - r, y0 - r, x1 - x0 + 1 + 2 * r, y1 - y0 + 1 + 2 * r));
  cv::Mat res;
  cv::matchTemplate(roi, tpl, res, cv::TM_CCOEFF_NORMED);
  // Rows of the band per column.
  const int w = res.cols, h = res.rows;
  std::vector<int> lo(static_cast<std::size_t>(w)), hi(static_cast<std::size_t>(w));
  std::size_t seg = 0;
  for (int i = 0; i < w; ++i) {
    const double x = x0 + i;
    while (seg + 2 < curve.size() && curve[seg + 1].x() < x) ++seg;
    const Vec2& a = curve[seg];
    const Vec2& b = curve[std::min(seg + 1, curve.size() - 1)];
    const double t = b.x() > a.x() ? std::clamp((x - a.x()) / (b.x() - a.x()), 0.0, 1.0) : 0.0;
    const double yl = a.y() + t * (b.y() - a.y());
    lo[static_cast<std::size_t>(i)] = std::max(0, static_cast<int>(std::ceil(yl - half_width)) - y0);
    hi[static_cast<std::size_t>(i)] = std::min(h - 1, static_cast<int>(std::floor(yl + half_width)) - y0);
  }
  for (int i = 0; i < w; ++i) {
    for (int j = lo[static_cast<std::size_t>(i)]; j <= hi[static_cast<std::size_t>(i)]; ++j) {
      const float v = res.at<float>(j, i);
      if (v > pk.ncc) {
        pk.ncc = v;
        pk.x = i;
        pk.y = j;
      }
    }
  }
  if (pk.ncc <= -1.0) return pk;
  for (int i = 0; i < w; ++i) {
    for (int j = lo[static_cast<std::size_t>(i)]; j <= hi[static_cast<std::size_t>(i)]; ++j) {
      if (std::abs(i - pk.x) < 3 && std::abs(j - pk.y) < 3) continue;
      const float v = res.at<float>(j, i);
      if (v <= pk.second) continue;
      bool local_max = true;
      for (int dj = -1; dj <= 1 && local_max; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          const int ii = i + di, jj = j + dj;
          if ((di || dj) && ii >= 0 && jj >= 0 && ii < w && jj < h && res.at<float>(jj, ii) > v) {
            local_max = false;
            break;
          }
        }
      }
      if (local_max) pk.second = v;
    }
  }
  pk.found = true;
  pk.x += x0;
  pk.y += y0;
  return pk;
}

// Best NCC over the centres within +-kRefineRadius of `centre`, sub-pixel.
// Not found when the window leaves the image or the best lies on its edge
// (the coarser level was wrong).
Peak search_window(const cv::Mat& img, const cv::Mat& tpl, int cx, int cy) {
  Peak pk;
  const int r = tpl.cols / 2, k = kRefineRadius;
  if (cx - k - r < 0 || cy - k - r < 0 || cx + k + r >= img.cols || cy + k + r >= img.rows) return pk;
  cv::Mat res;
  cv::matchTemplate(img(cv::Rect(cx - k - r, cy - k - r, 2 * (k + r) + 1, 2 * (k + r) + 1)), tpl, res,
                    cv::TM_CCOEFF_NORMED);
  cv::Point at;
  double best = 0.0;
  cv::minMaxLoc(res, nullptr, &best, nullptr, &at);
  if (at.x == 0 || at.y == 0 || at.x == res.cols - 1 || at.y == res.rows - 1) return pk;
  pk.found = true;
  pk.ncc = best;
  pk.x = cx - k + at.x;
  pk.y = cy - k + at.y;
  const double dx = parabola_offset(res.at<float>(at.y, at.x - 1), res.at<float>(at.y, at.x),
                                    res.at<float>(at.y, at.x + 1));
  const double dy = parabola_offset(res.at<float>(at.y - 1, at.x), res.at<float>(at.y, at.x),
                                    res.at<float>(at.y + 1, at.x));
  pk.subpix = Vec2(pk.x + dx, pk.y + dy);
  return pk;
}

cv::Mat patch(const cv::Mat& img, const Vec2& centre, int radius) {
  cv::Mat p;
  cv::getRectSubPix(img, cv::Size(2 * radius + 1, 2 * radius + 1),
                    cv::Point2f(static_cast<float>(centre.x()), static_cast<float>(centre.y())), p);
  return p;
}

// The corners of the left image, at most `per_cell` per grid cell, strongest
// first, at least `min_dist` apart, relative to the image's strongest;
// computed on `img` (a pyramid level), returned in its coordinates.
std::vector<cv::Point> grid_corners(const cv::Mat& img, const StereoConsistencyConfig& cfg, int margin,
                                    int min_dist, int block) {
  cv::Mat eig;
  cv::cornerMinEigenVal(img, eig, block, 3);
  double strongest = 0.0;
  cv::minMaxLoc(eig, nullptr, &strongest);
  std::vector<cv::Point> out;
  if (!(strongest > 0.0)) return out;
  const float floor_v = static_cast<float>(cfg.corner_quality * strongest);
  cv::Mat dil;
  cv::dilate(eig, dil, cv::Mat());
  struct Cand {
    float v;
    cv::Point p;
  };
  std::vector<Cand> cand;
  for (int gy = 0; gy < cfg.grid_rows; ++gy) {
    for (int gx = 0; gx < cfg.grid_cols; ++gx) {
      const int xa = std::max(margin, gx * img.cols / cfg.grid_cols);
      const int xb = std::min(img.cols - margin, (gx + 1) * img.cols / cfg.grid_cols);
      const int ya = std::max(margin, gy * img.rows / cfg.grid_rows);
      const int yb = std::min(img.rows - margin, (gy + 1) * img.rows / cfg.grid_rows);
      cand.clear();
      for (int y = ya; y < yb; ++y) {
        const float* e = eig.ptr<float>(y);
        const float* d = dil.ptr<float>(y);
        for (int x = xa; x < xb; ++x) {
          if (e[x] >= floor_v && e[x] >= d[x]) cand.push_back({e[x], cv::Point(x, y)});
        }
      }
      std::sort(cand.begin(), cand.end(), [](const Cand& a, const Cand& b) { return a.v > b.v; });
      int taken = 0;
      const std::size_t first = out.size();
      for (const Cand& c : cand) {
        if (taken >= cfg.corners_per_cell) break;
        bool near = false;
        for (std::size_t k = first; k < out.size() && !near; ++k) {
          near = std::abs(out[k].x - c.p.x) < min_dist && std::abs(out[k].y - c.p.y) < min_dist;
        }
        if (near) continue;
        out.push_back(c.p);
        ++taken;
      }
    }
  }
  return out;
}

}  // namespace

const char* to_string(ConsistencyStatus s) {
  switch (s) {
    case ConsistencyStatus::ok: return "ok";
    case ConsistencyStatus::bad_input: return "bad_input";
    case ConsistencyStatus::few_corners: return "few_corners";
    case ConsistencyStatus::few_matches: return "few_matches";
    case ConsistencyStatus::disagreeing: return "disagreeing";
    case ConsistencyStatus::model_unusable: return "model_unusable";
  }
  return "unknown";
}

StereoConsistencyCheck::StereoConsistencyCheck(const StereoModel& model, StereoConsistencyConfig cfg)
    : model_(model), cfg_(cfg) {
  const auto [Pl, Pr] = projection_matrices(model);
  const auto setup = [this](Camera& cam, const Mat34& P, CameraSide side) {
    cam.side = side;
    cam.P = P;
    const Eigen::Matrix3d M = P.leftCols<3>();
    const double n = M.row(2).norm();
    cam.finite = n > 1e-12 && std::abs(M.determinant()) > 1e-12 * std::pow(M.norm(), 3);
    if (cam.finite) {
      // Normalised so that P_row3 X is the depth in metres (Hartley &
      // Zisserman 6.2.3): the plausible depths then bound the search.
      cam.P /= (M.determinant() > 0.0 ? n : -n);
      cam.Minv = cam.P.leftCols<3>().inverse();
      cam.C << -cam.Minv * cam.P.col(3), 1.0;
    } else {
      Eigen::JacobiSVD<Mat34> svd(P, Eigen::ComputeFullV);
      cam.C = svd.matrixV().col(3);
    }
    if (!cam.P.allFinite()) usable_ = false;
  };
  setup(left_, Pl, CameraSide::left);
  setup(right_, Pr, CameraSide::right);
  F_ = fundamental_matrix(model);
  // The right camera's focal length from its normalised matrix (|m3| = 1):
  // fx = |m1 x m3| (Hartley & Zisserman 6.2.4), for every finite model.
  if (right_.finite) {
    const Eigen::Vector3d m1 = right_.P.row(0).head<3>(), m3 = right_.P.row(2).head<3>();
    model_focal_px_ = m1.cross(m3).norm();
  } else {
    model_focal_px_ = right_.P.row(0).head<3>().norm();  // affine: px per m at unit depth
  }
  if (!F_.allFinite() || !(F_.norm() > 0.0)) usable_ = false;
}

std::vector<Vec2> StereoConsistencyCheck::epipolar_curve(const Camera& from, const Camera& to,
                                                         const Vec2& px) const {
  const Vec2 ideal = undistort_observed(model_, from.side, px);
  const Eigen::Vector3d x(ideal.x(), ideal.y(), 1.0);
  constexpr int kSamples = 12;
  std::vector<Vec2> out;
  out.reserve(kSamples);
  for (int k = 0; k < kSamples; ++k) {
    const double f = static_cast<double>(k) / (kSamples - 1);
    Eigen::Vector4d X;
    if (from.finite) {
      // Uniform in inverse depth (uniform in disparity for a parallel rig),
      // from the nearest plausible depth to the farthest (w = 0: infinity).
      const double w_near = 1.0 / cfg_.min_depth_m;
      const double w_far = cfg_.max_depth_m > 0.0 ? 1.0 / cfg_.max_depth_m : 0.0;
      const double w = w_near + f * (w_far - w_near);
      X << w * from.C.head<3>() + from.Minv * x, w;
    } else {
      // An affine camera has no depth: +-5 m along its ray about the ray's
      // point nearest the torso origin.
      const Eigen::Matrix<double, 2, 3> A = from.P.topLeftCorner<2, 3>();
      const Eigen::Vector2d b = ideal - from.P.topRightCorner<2, 1>();
      const Vec3 p0 = A.transpose() * (A * A.transpose()).inverse() * b;
      X << p0 + (-5.0 + 10.0 * f) * from.C.head<3>().normalized(), 1.0;
    }
    const Eigen::Vector3d h = to.P * X;
    if (to.finite && !(h.z() > 0.0)) continue;
    const double hz = to.finite ? h.z() : 1.0;
    const Vec2 q = distort_ideal(model_, to.side, Vec2(h.x() / hz, h.y() / hz));
    if (q.allFinite()) out.push_back(q);
  }
  std::sort(out.begin(), out.end(), [](const Vec2& a, const Vec2& b) { return a.x() < b.x(); });
  return out;
}

double StereoConsistencyCheck::epipolar_residual_px(const Vec2& left_observed_px,
                                                    const Vec2& right_observed_px) const {
  const Vec2 l = undistort_observed(model_, CameraSide::left, left_observed_px);
  const Vec2 r = undistort_observed(model_, CameraSide::right, right_observed_px);
  Eigen::Vector3d line = F_ * Eigen::Vector3d(l.x(), l.y(), 1.0);
  // Oriented so that + is below the line (larger y) in the right image.
  if (line.y() < 0.0) line = -line;
  return line.dot(Eigen::Vector3d(r.x(), r.y(), 1.0)) / line.head<2>().norm();
}

StereoConsistency StereoConsistencyCheck::measure(const cv::Mat& left, const cv::Mat& right) const {
  StereoConsistency out;
  const auto refuse = [&out](ConsistencyStatus s, const std::string& why) {
    out.status = s;
    out.reason = why;
    return out;
  };
  const ImageSize& sz = model_.image;
  for (int c = 0; c < 2; ++c) {
    const cv::Mat& img = c == 0 ? left : right;
    const char* name = c == 0 ? "left" : "right";
    if (img.empty()) return refuse(ConsistencyStatus::bad_input, std::string(name) + " image is empty");
    if (img.type() != CV_8UC1) {
      return refuse(ConsistencyStatus::bad_input, std::string(name) + " image is not 8-bit mono");
    }
    if (img.cols != sz.width || img.rows != sz.height) {
      std::ostringstream s;
      s << name << " image is " << img.cols << "x" << img.rows << ", the model's is " << sz.width << "x"
        << sz.height;
      return refuse(ConsistencyStatus::bad_input, s.str());
    }
  }
  if (!usable_) return refuse(ConsistencyStatus::model_unusable, "the model has no epipolar geometry");

  const int L = std::max(1, cfg_.coarse_level);
  std::vector<cv::Mat> pl(static_cast<std::size_t>(L + 1)), pr(static_cast<std::size_t>(L + 1));
  pl[0] = left;
  pr[0] = right;
  for (int l = 1; l <= L; ++l) {
    cv::pyrDown(pl[static_cast<std::size_t>(l - 1)], pl[static_cast<std::size_t>(l)]);
    cv::pyrDown(pr[static_cast<std::size_t>(l - 1)], pr[static_cast<std::size_t>(l)]);
  }
  const double scale = std::ldexp(1.0, L);
  const int rc = template_radius(cfg_, L);
  // Corners at half resolution (stabler than single-pixel ones and 4x
  // cheaper), kept where the coarse template and the full-resolution one fit.
  const int margin0 = std::max((rc + 1) * static_cast<int>(scale), cfg_.patch_radius_px + kRefineRadius + 1);
  const std::vector<cv::Point> corners1 =
      grid_corners(pl[1], cfg_, (margin0 + 1) / 2, std::max(1, cfg_.corner_min_distance_px / 2), 3);
  out.corners = static_cast<int>(corners1.size());
  const int needed = cfg_.min_matches;
  if (out.corners < needed) {
    std::ostringstream s;
    s << "too few textured points: " << out.corners << " of " << needed << " needed";
    return refuse(ConsistencyStatus::few_corners, s.str());
  }

  const double hw_c = cfg_.band_half_width_px / scale;
  std::vector<char> cell_hit(static_cast<std::size_t>(cfg_.grid_cols * cfg_.grid_rows), 0);
  for (const cv::Point& c1 : corners1) {
    const Vec2 p0(2.0 * c1.x, 2.0 * c1.y);
    // Coarse: the whole band, a clear peak.
    std::vector<Vec2> curve = epipolar_curve(left_, right_, p0);
    if (curve.size() < 2) {
      ++out.outside;
      continue;
    }
    for (Vec2& q : curve) q /= scale;
    const cv::Mat tl = patch(pl[static_cast<std::size_t>(L)], p0 / scale, rc);
    const Peak coarse = search_band(pr[static_cast<std::size_t>(L)], tl, curve, hw_c);
    if (!coarse.found) {
      ++out.outside;
      continue;
    }
    const double dis = (1.0 - coarse.ncc) / std::max(1e-6, 1.0 - coarse.second);
    if (coarse.ncc < cfg_.min_ncc - 0.1 || dis > cfg_.max_dissimilarity_ratio) {
      ++out.no_clear_peak;
      continue;
    }
    // No twin: a repeated structure (the monkey board's fingers, a grating)
    // whose true match is hidden or outside the right image matches a
    // neighbour there, as clearly as the true one would be matched. Its
    // twins show in the left image itself, along the same line: the corner
    // is kept only when its best twin there, within the band's length either
    // side, is clearly worse than its match.
    {
      const Vec2 c0 = p0 / scale;
      const double span = curve.back().x() - curve.front().x();
      const double slope = span > 0.0 ? (curve.back().y() - curve.front().y()) / span : 0.0;
      const std::vector<Vec2> self{c0 - Vec2(span, slope * span), c0 + Vec2(span, slope * span)};
      const Peak twin = search_band(pl[static_cast<std::size_t>(L)], tl, self, hw_c);
      if (twin.found && (1.0 - coarse.ncc) / std::max(1e-6, 1.0 - twin.second) > cfg_.max_dissimilarity_ratio) {
        ++out.no_clear_peak;
        continue;
      }
    }
    // Left-right: the right peak's own best in the left band is the corner.
    std::vector<Vec2> back = epipolar_curve(right_, left_, Vec2(coarse.x, coarse.y) * scale);
    if (back.size() < 2) {
      ++out.outside;
      continue;
    }
    for (Vec2& q : back) q /= scale;
    const cv::Mat trc = patch(pr[static_cast<std::size_t>(L)], Vec2(coarse.x, coarse.y), rc);
    const Peak rev = search_band(pl[static_cast<std::size_t>(L)], trc, back, hw_c);
    if (!rev.found || (Vec2(rev.x, rev.y) - p0 / scale).lpNorm<Eigen::Infinity>() > 1.0) {
      ++out.left_right_failed;
      continue;
    }
    // The reverse peak must be clear too: a repeated structure (the monkey
    // board's fingers) whose true match has left the right image matches a
    // neighbour there, and only the left band then holds both candidates.
    if ((1.0 - rev.ncc) / std::max(1e-6, 1.0 - rev.second) > cfg_.max_dissimilarity_ratio) {
      ++out.no_clear_peak;
      continue;
    }
    // Finer levels: +-2 px windows about twice the coarser peak.
    Vec2 est(coarse.x, coarse.y);
    Peak fine;
    bool lost = false;
    for (int l = L - 1; l >= 0 && !lost; --l) {
      const double s = std::ldexp(1.0, l);
      const cv::Mat t = patch(pl[static_cast<std::size_t>(l)], p0 / s, template_radius(cfg_, l));
      fine = search_window(pr[static_cast<std::size_t>(l)], t, static_cast<int>(std::lround(2.0 * est.x())),
                           static_cast<int>(std::lround(2.0 * est.y())));
      if (!fine.found) lost = true;
      else est = Vec2(fine.x, fine.y);
    }
    if (lost || fine.ncc < cfg_.min_ncc) {
      ++out.no_clear_peak;
      continue;
    }
    // Full-resolution left-right: the right patch found back at the corner.
    const cv::Mat tr = patch(pr[0], Vec2(fine.x, fine.y), cfg_.patch_radius_px);
    const Peak fine_back = search_window(pl[0], tr, static_cast<int>(p0.x()), static_cast<int>(p0.y()));
    if (!fine_back.found ||
        (fine_back.subpix - p0 - (Vec2(fine.x, fine.y) - fine.subpix)).norm() > cfg_.left_right_tolerance_px) {
      ++out.left_right_failed;
      continue;
    }
    ConsistencyMatch m;
    m.left_px = p0;
    m.right_px = fine.subpix;
    m.ncc = fine.ncc;
    m.residual_px = epipolar_residual_px(p0, fine.subpix);
    out.matches.push_back(m);
  }
  out.matched = static_cast<int>(out.matches.size());
  const int needed_here = std::max(needed, static_cast<int>(std::ceil(cfg_.min_agreeing_fraction * out.matched)));
  if (out.matched < needed) {
    std::ostringstream s;
    s << "too few matched points: " << out.matched << " of " << needed << " needed (" << out.corners
      << " corners: " << out.no_clear_peak << " without a clear peak, " << out.left_right_failed
      << " failed the left-right check, " << out.outside << " outside the image)";
    return refuse(ConsistencyStatus::few_matches, s.str());
  }
  consensus(out, sz);
  if (out.agreeing < needed_here) {
    std::ostringstream s;
    s << "matches disagree: " << out.agreeing << " of " << out.matched << " agree, " << needed_here << " needed";
    return refuse(ConsistencyStatus::disagreeing, s.str());
  }
  std::vector<double> residuals, a, dev;
  for (const ConsistencyMatch& m : out.matches) {
    if (!m.agrees) continue;
    residuals.push_back(m.residual_px);
    a.push_back(std::abs(m.residual_px));
    const int gx = std::clamp(static_cast<int>(m.left_px.x() * cfg_.grid_cols / sz.width), 0, cfg_.grid_cols - 1);
    const int gy = std::clamp(static_cast<int>(m.left_px.y() * cfg_.grid_rows / sz.height), 0, cfg_.grid_rows - 1);
    cell_hit[static_cast<std::size_t>(gy * cfg_.grid_cols + gx)] = 1;
  }
  out.cells_covered = static_cast<int>(std::count(cell_hit.begin(), cell_hit.end(), 1));
  out.median_signed_px = median_of(residuals);
  for (double r : residuals) dev.push_back(std::abs(r - out.median_signed_px));
  out.median_abs_px = median_of(a);
  out.spread_px = 1.4826 * median_of(dev);
  out.status = ConsistencyStatus::ok;
  return out;
}

void StereoConsistencyCheck::consensus(StereoConsistency& out, const ImageSize& sz) const {
  // Columns from the centre in focal lengths, so that the slopes are roll
  // angles and the system is well scaled.
  const double f = std::max(1.0, model_focal_px_);
  const double cx = 0.5 * (sz.width - 1), cy = 0.5 * (sz.height - 1);
  const std::size_t n = out.matches.size();
  // A field no knock of the rig could make (a turn above max_knock_deg)
  // is not a consensus: with three free terms a few false matches can
  // otherwise be fitted by a field that bends through them.
  const double max_term = f * std::tan(cfg_.max_knock_deg * M_PI / 180.0);
  const auto plausible = [max_term](const Eigen::Vector3d& c) {
    return std::abs(c.x()) <= max_term && std::abs(c.y()) <= max_term && std::abs(c.z()) <= max_term;
  };
  std::vector<Eigen::Vector3d> rows(n);
  std::vector<double> d(n), disparity(n);
  for (std::size_t i = 0; i < n; ++i) disparity[i] = (out.matches[i].left_px.x() - out.matches[i].right_px.x()) / f;
  // The disparity term about the matches' median disparity: without it, when
  // the disparities hardly differ, that term and the offset could not be
  // told apart; this way the offset is the field at the typical depth.
  const double disparity_mid = median_of(disparity);
  for (std::size_t i = 0; i < n; ++i) {
    const ConsistencyMatch& m = out.matches[i];
    const double xl = (m.left_px.x() - cx) / f, xr = (m.right_px.x() - cx) / f, y = (m.right_px.y() - cy) / f;
    // A tilt moves a row by f (1 + y^2) angle (the small-rotation flow).
    rows[i] = Eigen::Vector3d(1.0 + y * y, 0.5 * (xl + xr), xl - xr - disparity_mid);
    d[i] = m.residual_px;
  }
  const auto agrees = [&](const Eigen::Vector3d& c, std::size_t i) {
    return std::abs(d[i] - rows[i].dot(c)) <= cfg_.inlier_px + cfg_.inlier_fraction * std::abs(c.x());
  };
  // Deterministic triples: all of them for a few matches, else a fixed
  // pseudo-random subset (the verdict of a pair must not depend on a clock).
  Eigen::Vector3d best = Eigen::Vector3d::Zero();
  int best_count = -1;
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  const auto next = [&state, n]() {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return static_cast<std::size_t>(state % n);
  };
  const bool all = n <= 24;
  const std::size_t trials = all ? n * (n - 1) * (n - 2) / 6 : 2000;
  std::size_t ia = 0, ib = 1, ic = 2;
  for (std::size_t t = 0; t < trials; ++t) {
    if (all) {
      if (t > 0 && ++ic == n) {
        if (++ib == n - 1) {
          ++ia;
          ib = ia + 1;
        }
        ic = ib + 1;
      }
    } else {
      ia = next();
      ib = next();
      ic = next();
      if (ia == ib || ib == ic || ia == ic) continue;
    }
    Eigen::Matrix3d A;
    A.row(0) = rows[ia].transpose();
    A.row(1) = rows[ib].transpose();
    A.row(2) = rows[ic].transpose();
    const Eigen::Vector3d b(d[ia], d[ib], d[ic]);
    const Eigen::Vector3d c = solve_field(A.transpose() * A, A.transpose() * b);
    if (!c.allFinite() || !plausible(c)) continue;
    int count = 0;
    for (std::size_t i = 0; i < n; ++i) count += agrees(c, i) ? 1 : 0;
    if (count > best_count) {
      best_count = count;
      best = c;
    }
  }
  // Refit on the agreeing matches (least squares), then take them again.
  for (int it = 0; it < 2 && best_count >= 3; ++it) {
    Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      if (!agrees(best, i)) continue;
      AtA += rows[i] * rows[i].transpose();
      Atb += rows[i] * d[i];
    }
    const Eigen::Vector3d c = solve_field(AtA, Atb);
    if (!c.allFinite() || !plausible(c)) break;
    int count = 0;
    for (std::size_t i = 0; i < n; ++i) count += agrees(c, i) ? 1 : 0;
    if (count < best_count) break;
    best = c;
    best_count = count;
  }
  out.agreeing = 0;
  for (std::size_t i = 0; i < n; ++i) {
    out.matches[i].agrees = agrees(best, i);
    out.agreeing += out.matches[i].agrees ? 1 : 0;
  }
  out.field_offset_px = best.x();
  out.field_slope_px = best.y();
  out.field_disparity_px = best.z();
}

StereoConsistency measure_stereo_consistency(const cv::Mat& left, const cv::Mat& right, const StereoModel& model,
                                             const StereoConsistencyConfig& cfg) {
  return StereoConsistencyCheck(model, cfg).measure(left, right);
}

}  // namespace tdh::vision
