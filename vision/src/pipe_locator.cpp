#include "tdh/vision/pipe_locator.hpp"

#include "tdh/vision/geometry.hpp"
#include "tdh/vision/select.hpp"
#include "tdh/vision/triangulation.hpp"

#include <Eigen/SVD>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string_view>
#include <tuple>

namespace tdh::vision {

const char* to_string(PipeStatus s) {
  switch (s) {
    case PipeStatus::found: return "found";
    case PipeStatus::bad_image: return "bad image";
    case PipeStatus::overexposed: return "overexposed";
    case PipeStatus::camera_black: return "camera black";
    case PipeStatus::no_contrast: return "no contrast";
    case PipeStatus::no_band: return "no dark band of the pipe's width";
    case PipeStatus::no_stereo_match: return "no stereo band pair is a pipe of the expected diameter in the workspace";
    case PipeStatus::ambiguous: return "more than one plausible pipe";
    case PipeStatus::parallel_to_plane: return "pipe axis does not cross the gripper plane";
    case PipeStatus::low_confidence: return "pipe axis too weakly supported";
    case PipeStatus::wrong_diameter: return "a pipe of another diameter than the job's";
  }
  return "unknown";
}

namespace {

// Small deterministic generator for RANSAC: vision/ holds no global state, and
// the same frame must give the same answer.
struct XorShift {
  std::uint64_t s;
  std::uint64_t next() {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  }
  int below(int n) { return static_cast<int>(next() % static_cast<std::uint64_t>(n)); }
};

Vec3 camera_centre(const Mat34& P) {
  Eigen::JacobiSVD<Mat34> svd(P, Eigen::ComputeFullV);
  const Eigen::Vector4d c = svd.matrixV().col(3);
  return c.head<3>() / c(3);
}

// x = a + b y through the points with the given indices (least squares in x).
bool fit_x_of_y(const std::vector<Vec2>& pts, const std::vector<int>& idx, double& a, double& b) {
  double sy = 0, sx = 0, syy = 0, sxy = 0;
  for (int i : idx) {
    const Vec2& p = pts[static_cast<std::size_t>(i)];
    sy += p.y();
    sx += p.x();
    syy += p.y() * p.y();
    sxy += p.x() * p.y();
  }
  const double n = static_cast<double>(idx.size());
  const double den = n * syy - sy * sy;
  if (n < 2 || std::abs(den) < 1e-9) return false;
  b = (n * sxy - sy * sx) / den;
  a = (sx - b * sy) / n;
  return true;
}

// The positions of idx sorted by their points' rows. The scan gives its
// points row by row, so they mostly are in order already.
void row_order(const std::vector<Vec2>& pts, const std::vector<int>& idx, std::vector<std::size_t>& order) {
  const std::size_t n = idx.size();
  order.resize(n);
  for (std::size_t k = 0; k < n; ++k) order[k] = k;
  auto y_at = [&](std::size_t k) { return pts[static_cast<std::size_t>(idx[k])].y(); };
  bool in_rows = true;
  for (std::size_t k = 1; k < n && in_rows; ++k) in_rows = y_at(k) >= y_at(k - 1);
  if (!in_rows) std::sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) { return y_at(i) < y_at(j); });
}

// The part of the residuals from x = a + b y that is not point noise (px):
// the square root of their variance less half the mean square of their
// row-to-row differences, which is that variance when the residuals are
// independent noise. One straight band: about 0, however noisy; two bands
// in line but offset, read as one: their offsets and slopes against the
// compromise line, half a pixel and more. `order`: row_order of idx.
double structured_residual(const std::vector<Vec2>& pts, const std::vector<int>& idx, const std::vector<std::size_t>& order,
                           double a, double b) {
  const std::size_t n = idx.size();
  if (n < 8) return 0.0;
  auto res_of = [&](std::size_t k) {
    const Vec2& p = pts[static_cast<std::size_t>(idx[k])];
    return p.x() - (a + b * p.y());
  };
  double mean = 0.0;
  for (std::size_t k = 0; k < n; ++k) mean += res_of(k);
  mean /= static_cast<double>(n);
  double var = 0.0, diff = 0.0, prev = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = res_of(order[k]);
    var += (r - mean) * (r - mean);
    if (k > 0) diff += (r - prev) * (r - prev);
    prev = r;
  }
  var /= static_cast<double>(n);
  const double noise = diff / (2.0 * static_cast<double>(n - 1));
  return std::sqrt(std::max(0.0, var - noise));
}

// A few inliers past a stretch of rows without any, at either end of a
// line: points that lie on the line's extension by chance (a plank seam's
// dash, a grating bar's knot of the band's width), not the band. One such
// point past the pipe's end makes the band end there. Each end leaves out
// a group of fewer than kFew inliers that more than kGapRows scanned rows
// without one separate from the rest, then looks again. `order`: row_order
// of idx; returned: the positions in `order` of the core's first and last
// inlier.
std::pair<std::size_t, std::size_t> core_of(const std::vector<Vec2>& pts, const std::vector<int>& idx,
                                            const std::vector<std::size_t>& order, int row_step) {
  constexpr std::size_t kFew = 4;
  constexpr int kGapRows = 10;
  const std::size_t n = idx.size();
  auto y_of = [&](std::size_t k) { return pts[static_cast<std::size_t>(idx[order[k]])].y(); };
  const double gap = static_cast<double>(kGapRows) * row_step;
  std::size_t first = 0, last = n;  // the core: order[first .. last - 1]
  for (bool again = true; again && last - first >= 2 * kFew;) {
    again = false;
    for (std::size_t k = first + 1; k < first + kFew && k < last; ++k) {
      if (y_of(k) - y_of(k - 1) > gap) {
        first = k;
        again = true;
        break;
      }
    }
    for (std::size_t k = last - 1; k + kFew > last && k > first; --k) {
      if (y_of(k) - y_of(k - 1) > gap) {
        last = k;
        again = true;
        break;
      }
    }
  }
  return {first, last - 1};
}

// Where the image line l (homogeneous) meets x = a + b y.
bool meet(const Eigen::Vector3d& l, double a, double b, Vec2& out) {
  const double den = l(0) * b + l(1);
  if (std::abs(den) < 1e-12) return false;
  const double y = -(l(0) * a + l(2)) / den;
  out = Vec2(a + b * y, y);
  return true;
}

// Adaptive RANSAC stop: the draws of two points needed to have drawn an
// all-inlier pair with 99.9 % probability at the inlier share seen so far
// (at least 8, so that a lucky early pair is still challenged).
int ransac_iterations_needed(double inlier_share) {
  const double w2 = std::clamp(inlier_share * inlier_share, 1e-6, 1.0 - 1e-9);
  const double n = std::log(1e-3) / std::log(1.0 - w2);
  return std::max(8, static_cast<int>(std::ceil(std::min(n, 1e6))));
}

// How many of the points (xs[i], ys[i]) lie within tol of x = a + b y: the
// inner loop of the 2-D RANSAC, four points per step with SSE2.
int count_near(const float* xs, const float* ys, int n, float a, float b, float tol) {
  int count = 0, i = 0;
#if defined(__SSE2__)
  const __m128 va = _mm_set1_ps(a), vb = _mm_set1_ps(b), vt = _mm_set1_ps(tol), sign = _mm_set1_ps(-0.0f);
  __m128i acc = _mm_setzero_si128();
  for (; i + 4 <= n; i += 4) {
    const __m128 r = _mm_sub_ps(_mm_loadu_ps(xs + i), _mm_add_ps(va, _mm_mul_ps(vb, _mm_loadu_ps(ys + i))));
    // A true lane of the compare is all ones, -1 as an integer.
    acc = _mm_sub_epi32(acc, _mm_castps_si128(_mm_cmplt_ps(_mm_andnot_ps(sign, r), vt)));
  }
  alignas(16) int lanes[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(lanes), acc);
  count = lanes[0] + lanes[1] + lanes[2] + lanes[3];
#endif
  for (; i < n; ++i) {
    if (std::abs(xs[i] - (a + b * ys[i])) < tol) ++count;
  }
  return count;
}

// Stereo points per image of a band pair: a coarse pass, then the final fit.
constexpr int kCoarsePoints = 20;
constexpr int kFinePoints = 128;

PipeResult refuse(PipeStatus s, std::string reason) {
  PipeResult r;
  r.status = s;
  r.reason = std::move(reason);
  return r;
}

// The taper of a pipe (see PipeResult::taper_per_m) from each image's width
// ratios and their places on the axis: the Theil-Sen slope (the median of the
// slopes of every pair of samples 5 cm or more apart) of the ratios, each
// image's over its own median, so that a bias between the two images' widths
// is no taper. Robust to a tool joint or a glint on part of the band.
double taper(const std::vector<double> (&ratios)[2], const std::vector<double> (&along)[2]) {
  std::vector<std::pair<double, double>> pts;  // (place, normalised ratio)
  double lo = INFINITY, hi = -INFINITY;
  for (int side = 0; side < 2; ++side) {
    std::vector<double> r = ratios[side];
    if (r.size() < 5) return NAN;
    const double med = median_of(r);
    if (!(med > 0.0)) return NAN;
    for (std::size_t i = 0; i < ratios[side].size(); ++i) {
      pts.emplace_back(along[side][i], ratios[side][i] / med);
      lo = std::min(lo, along[side][i]);
      hi = std::max(hi, along[side][i]);
    }
  }
  if (hi - lo < 0.3) return NAN;
  std::vector<double> slopes;
  slopes.reserve(pts.size() * pts.size() / 2);
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = i + 1; j < pts.size(); ++j) {
      const double ds = pts[j].first - pts[i].first;
      if (std::abs(ds) >= 0.05) slopes.push_back((pts[j].second - pts[i].second) / ds);
    }
  if (slopes.size() < 20) return NAN;
  return median_of(slopes);
}

}  // namespace

// Two refusals of a band pair that the single-edge fallback must not undo.
constexpr const char* kOtherDiameter = "diameter differs from the pipe's";
constexpr const char* kDiametersDiffer = "the images measure different diameters";

struct PipeLocator::Candidate {
  LineFit axis1;
  double diameter_m = 0.0;
  double taper_per_m = NAN;
  Vec3 grab_point_m = Vec3::Zero();
  Vec3 axis_point0 = Vec3::Zero();
  Vec3 axis_dir0 = Vec3::UnitZ();
  long inliers = 0;
  long total = 0;
  double grab_sigma_m = 0.0;  // standard error of the fitted axis where it crosses the plane
  PlaneIntersectionStatus plane = PlaneIntersectionStatus::invalid_input;
  const char* why = "";  // the check a rejected candidate failed
  bool consistent = false;  // the pair is one pipe of the expected diameter in view (maybe outside the workspace)
  bool other_size = false;  // one straight vertical pipe of another diameter, crossing the plane in the workspace
  bool dim_pair = false;    // its two bands as dark as each other only with darkness_floor added to both
  int left_line = -1, right_line = -1;
  std::array<PipeResult::Edges, 2> edges;  // of a candidate that passed (PipeResult::band_edges)
};

namespace {

// The median width of a centre line's band points; 0 without points.
double median_width(const BandScan& scan, const std::vector<int>& inliers) {
  std::vector<float> w;
  w.reserve(inliers.size());
  for (int i : inliers) w.push_back(scan.points[static_cast<std::size_t>(i)].width_px);
  if (w.empty()) return 0.0;
  return static_cast<double>(median_of(w));
}

// The band's two edges on the rows of a centre line's points: centre -+ half
// the measured width, in row order, every few rows.
PipeResult::Edges band_edges_of(const BandScan& scan, const std::vector<int>& inliers) {
  std::vector<const BandPoint*> pts;
  pts.reserve(inliers.size());
  for (int i : inliers) pts.push_back(&scan.points[static_cast<std::size_t>(i)]);
  std::sort(pts.begin(), pts.end(), [](const BandPoint* a, const BandPoint* b) { return a->centre_px.y() < b->centre_px.y(); });
  PipeResult::Edges e;
  const std::size_t step = std::max<std::size_t>(1, (pts.size() + PipeResult::kEdgeSamples - 1) / PipeResult::kEdgeSamples);
  for (std::size_t k = 0; k < pts.size(); k += step) {
    const BandPoint& p = *pts[k];
    e.first.emplace_back(p.centre_px.x() - 0.5 * p.width_px, p.centre_px.y());
    e.second.emplace_back(p.centre_px.x() + 0.5 * p.width_px, p.centre_px.y());
  }
  return e;
}

}  // namespace

PipeLocator::PipeLocator(const StereoModel& model, PipeLocatorConfig cfg)
    : model_(model),
      cfg_(cfg),
      widths_left_(model.image, 16),
      widths_right_(model.image, 16) {
  std::tie(P_left_, P_right_) = projection_matrices(model_);
  F_ = fundamental_matrix(model_);
  centre_left_ = camera_centre(P_left_);
  centre_right_ = camera_centre(P_right_);
  if (model_.method == ModelMethod::dlt || model_.method == ModelMethod::refined) by_planes_ = LineTriangulator(P_left_, P_right_);
  for (int side = 0; side < 2; ++side) {
    const Eigen::FullPivLU<Eigen::Matrix3d> lu((side == 0 ? P_left_ : P_right_).leftCols<3>());
    ray_ok_[side] = lu.isInvertible();
    if (ray_ok_[side]) ray_of_pixel_[side] = lu.inverse();
  }
  for (int side = 0; side < 2; ++side) {
    double worst = 0.0;
    for (double y = -100.0; y <= model_.image.height + 100.0; y += 16.0) {
      for (double x = -100.0; x <= model_.image.width + 100.0; x += 16.0) {
        const Vec2 o(x, y);
        worst = std::max(worst, (undistort_observed(model_, side == 0 ? CameraSide::left : CameraSide::right, o) - o).norm());
      }
    }
    max_distortion_px_[side] = worst + 1.0;
  }
  // Expected band width over each image: the pipe's diameter projected from a
  // grid over the plausible region, binned by where it lands.
  const double r = 0.5 * cfg_.pipe_diameter_m;
  const double step = 0.06;
  for (double x = -cfg_.lateral_m; x <= cfg_.lateral_m + 1e-9; x += step) {
    for (double z = cfg_.forward_m[0]; z <= cfg_.forward_m[1] + 1e-9; z += step) {
      for (double h = cfg_.height_m[0]; h <= cfg_.height_m[1] + 1e-9; h += step) {
        const Vec3 p(x, -h, z);
        for (int side = 0; side < 2; ++side) {
          const Vec3& c = side == 0 ? centre_left_ : centre_right_;
          const Vec3 s = Vec3::UnitY().cross(p - c).normalized();
          const auto m = project_model(model_, p);
          const auto mp = project_model(model_, p + r * s);
          const auto mm = project_model(model_, p - r * s);
          if (!m || !mp || !mm) continue;
          const Vec2 px = side == 0 ? m->first : m->second;
          if (!model_.image.contains(px)) continue;
          const double w = side == 0 ? (mp->first - mm->first).norm() : (mp->second - mm->second).norm();
          WidthTable& t = side == 0 ? widths_left_ : widths_right_;
          const std::size_t i = t.index(px.x(), px.y());
          t.min_px[i] = std::min(t.min_px[i], static_cast<float>(w));
          t.max_px[i] = std::max(t.max_px[i], static_cast<float>(w));
        }
      }
    }
  }
  // Widen each bin by its neighbours (the grid is coarser than the bins near
  // the far edge), by the tolerance, and by the row-width growth of a tilted band.
  const double slope_gain = std::sqrt(1.0 + cfg_.max_image_slope * cfg_.max_image_slope);
  // The size search's tables: the same, for the range of sizes around the job's.
  wide_left_ = widths_left_;
  wide_right_ = widths_right_;
  for (WidthTable* t : {&wide_left_, &wide_right_}) {
    for (std::size_t i = 0; i < t->min_px.size(); ++i) {
      if (t->min_px[i] > t->max_px[i]) continue;
      t->min_px[i] = static_cast<float>(t->min_px[i] * cfg_.size_search[0]);
      t->max_px[i] = static_cast<float>(t->max_px[i] * cfg_.size_search[1]);
    }
  }
  for (WidthTable* t : {&widths_left_, &widths_right_, &wide_left_, &wide_right_}) {
    const WidthTable src = *t;
    for (int row = 0; row < t->rows; ++row) {
      for (int col = 0; col < t->cols; ++col) {
        float lo = 1e9f, hi = -1.0f;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = row + dr, cc = col + dc;
            if (rr < 0 || cc < 0 || rr >= t->rows || cc >= t->cols) continue;
            const std::size_t j = static_cast<std::size_t>(rr) * t->cols + cc;
            if (src.min_px[j] > src.max_px[j]) continue;
            lo = std::min(lo, src.min_px[j]);
            hi = std::max(hi, src.max_px[j]);
          }
        }
        const std::size_t i = static_cast<std::size_t>(row) * t->cols + col;
        if (hi < 0.0f) continue;
        t->min_px[i] = static_cast<float>(lo * (1.0 - cfg_.width_tolerance) - 0.5);
        t->max_px[i] = static_cast<float>(hi * (1.0 + cfg_.width_tolerance) * slope_gain + 0.5);
      }
    }
  }
}

bool PipeLocator::triangulate_ideal(const Vec2& l, const Vec2& r, Vec3& p1) const {
  const Triangulation t = model_.method == ModelMethod::sdlt ? triangulate_sdlt(model_.H, l, r)
                                                             : triangulate_linear(P_left_, P_right_, l, r);
  if (!t.ok()) return false;
  p1 = t.p1;
  return true;
}

bool PipeLocator::seen_in_other(int good, const Vec2& g, double w, double depth_scale, Vec2& out, double* w_other) const {
  if (!(w > 0.0)) return false;
  const Mat34& P = good == 0 ? P_left_ : P_right_;
  const Mat34& Q = good == 0 ? P_right_ : P_left_;
  const Vec3& c = good == 0 ? centre_left_ : centre_right_;
  // The ray of g: P (c + s d) is proportional to (g, 1) for every s.
  if (!ray_ok_[good]) return false;
  Vec3 d = (ray_of_pixel_[good] * g.homogeneous()).normalized();
  if (d.z() < 0.0) d = -d;  // forward, into the scene ({1}: z ahead of the torso)
  auto image_of = [](const Mat34& A, const Vec3& x, Vec2& px) {
    const Eigen::Vector3d h = A * x.homogeneous();
    if (std::abs(h.z()) < 1e-12) return false;
    px = h.hnormalized();
    return true;
  };
  // The width of the pipe at 1 m along the ray; a band's width falls as
  // one over its distance.
  const Vec3 p1 = c + d;
  const Vec3 s = Vec3::UnitY().cross(d).normalized();
  const double r = 0.5 * cfg_.pipe_diameter_m;
  Vec2 a, b;
  if (!image_of(P, p1 + r * s, a) || !image_of(P, p1 - r * s, b)) return false;
  const double dist = (a - b).norm() / w * depth_scale;
  const Vec3 x = c + dist * d;
  if (!image_of(Q, x, out)) return false;
  if (w_other != nullptr) {
    // The same pipe's width in the other image: its diameter across that
    // camera's line of sight.
    const Vec3& c2 = good == 0 ? centre_right_ : centre_left_;
    const Vec3 s2 = Vec3::UnitY().cross(x - c2).normalized();
    Vec2 a2, b2;
    if (!image_of(Q, x + r * s2, a2) || !image_of(Q, x - r * s2, b2)) return false;
    Vec2 a1, b1;
    const Vec3 s1 = Vec3::UnitY().cross(x - c).normalized();
    if (!image_of(P, x + r * s1, a1) || !image_of(P, x - r * s1, b1)) return false;
    // As a ratio to this image's width at the same point (w itself carries
    // the measurement's noise).
    *w_other = w * (a2 - b2).norm() / std::max(1e-9, (a1 - b1).norm());
  }
  return true;
}

bool PipeLocator::in_region(const Vec3& p1) const {
  return std::abs(p1.x()) <= cfg_.lateral_m && p1.z() >= cfg_.forward_m[0] && p1.z() <= cfg_.forward_m[1] &&
         -p1.y() >= cfg_.height_m[0] && -p1.y() <= cfg_.height_m[1];
}

double PipeLocator::expected_row_width(const Vec3& p1, const Vec3& axis1, double slope, int side) const {
  const Vec3 s = axis1.cross(p1 - (side == 0 ? centre_left_ : centre_right_)).normalized();
  const double r = 0.5 * cfg_.pipe_diameter_m;
  const auto mp = project_model(model_, p1 + r * s);
  const auto mm = project_model(model_, p1 - r * s);
  if (!mp || !mm) return 0.0;
  // The scan measures along rows: a band at slope dx/dy is wider by sqrt(1 + slope^2).
  const double w = side == 0 ? (mp->first - mm->first).norm() : (mp->second - mm->second).norm();
  return w * std::sqrt(1.0 + slope * slope);
}

void PipeLocator::fit_lines(const std::vector<Vec2>& pts, std::vector<Line2>& lines, int max_lines, double min_density) const {
  lines.clear();
  std::vector<char> used(pts.size(), 0);
  XorShift rng{0x9E3779B97F4A7C15ULL};
  std::vector<int> inl;
  std::vector<int> free_idx;
  std::vector<float> fx, fy;  // the free points, contiguous for the inlier count
  std::vector<std::size_t> order;
  for (int k = 0; k < max_lines; ++k) {
    // The compactions here and below write every point and move on by the
    // test's outcome, without a branch: which points of a frame are taken
    // is new on every frame, and a branch on it mispredicts.
    free_idx.resize(pts.size());
    fx.resize(pts.size());
    fy.resize(pts.size());
    std::size_t nf = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      free_idx[nf] = static_cast<int>(i);
      fx[nf] = static_cast<float>(pts[i].x());
      fy[nf] = static_cast<float>(pts[i].y());
      nf += used[i] ? 0 : 1;
    }
    free_idx.resize(nf);
    fx.resize(nf);
    fy.resize(nf);
    const int n_free = static_cast<int>(free_idx.size());
    if (n_free < cfg_.min_line_points) return;
    int best_count = 0;
    double best_a = 0, best_b = 0;
    int needed = cfg_.ransac_iterations;
    for (int it = 0; it < needed; ++it) {
      const int ip = rng.below(n_free), iq = rng.below(n_free);
      const double dy = fy[static_cast<std::size_t>(iq)] - fy[static_cast<std::size_t>(ip)];
      if (std::abs(dy) < 20.0) continue;
      const double b = (fx[static_cast<std::size_t>(iq)] - fx[static_cast<std::size_t>(ip)]) / dy;
      if (std::abs(b) > cfg_.max_image_slope) continue;
      const double a = fx[static_cast<std::size_t>(ip)] - b * fy[static_cast<std::size_t>(ip)];
      const double tol = cfg_.line_inlier_px * std::sqrt(1.0 + b * b);
      const int count = count_near(fx.data(), fy.data(), n_free, static_cast<float>(a), static_cast<float>(b),
                                   static_cast<float>(tol));
      if (count > best_count) {
        best_count = count;
        best_a = a;
        best_b = b;
        needed = std::min(needed, ransac_iterations_needed(static_cast<double>(count) / n_free));
      }
    }
    if (best_count < cfg_.min_line_points) return;
    // Least squares on the inliers, then the inliers of the refined line.
    double a = best_a, b = best_b;
    for (int pass = 0; pass < 2; ++pass) {
      const double tol = cfg_.line_inlier_px * std::sqrt(1.0 + b * b);
      inl.resize(free_idx.size());
      std::size_t n_in = 0;
      for (int i : free_idx) {
        const Vec2& s = pts[static_cast<std::size_t>(i)];
        inl[n_in] = i;
        n_in += std::abs(s.x() - (a + b * s.y())) < tol ? 1 : 0;
      }
      inl.resize(n_in);
      if (!fit_x_of_y(pts, inl, a, b)) return;
    }
    Line2 line;
    line.a = a;
    line.b = b;
    row_order(pts, inl, order);
    line.bend_px = structured_residual(pts, inl, order, a, b);
    line.inliers = inl;
    line.y_min = 1e9;
    line.y_max = -1e9;
    for (int i : inl) {
      used[static_cast<std::size_t>(i)] = 1;
      line.y_min = std::min(line.y_min, pts[static_cast<std::size_t>(i)].y());
      line.y_max = std::max(line.y_max, pts[static_cast<std::size_t>(i)].y());
    }
    if (!inl.empty()) {
      const auto [top, bottom] = core_of(pts, inl, order, std::max(1, cfg_.scan.row_step));
      line.core_top.point = inl[order[top]];
      line.core_bottom.point = inl[order[bottom]];
      line.core_top.y = pts[static_cast<std::size_t>(line.core_top.point)].y();
      line.core_bottom.y = pts[static_cast<std::size_t>(line.core_bottom.point)].y();
    }
    const double rows = (line.y_max - line.y_min) / std::max(1, cfg_.scan.row_step) + 1.0;
    if (static_cast<int>(inl.size()) >= cfg_.min_line_points && std::abs(b) <= cfg_.max_image_slope &&
        line.y_max - line.y_min >= cfg_.min_line_span_px && static_cast<double>(inl.size()) >= min_density * rows) {
      lines.push_back(std::move(line));
    }
  }
}

void PipeLocator::mark_open_ends(const BandScan& scan, const cv::Mat& img, const BandScan& thresholds,
                                 std::vector<Line2>& lines) const {
  const double margin = 4.0 * std::max(1, cfg_.scan.row_step);
  const double w = model_.image.width, h = model_.image.height;
  // Dark beyond the end: the band's centre line, followed 3 to 12 rows past
  // its last point, stays below the scan's threshold in every row. Then the
  // band does not end there: it runs on into something as dark (a stand
  // it crosses or touches, whose dark run is too wide to be a band, or a
  // shadow), and the row where it stops being read is not the pipe's end.
  auto dark_beyond = [&](const BandPoint& p, double slope, double dir) {
    int seen = 0, dark = 0;
    for (int k = 3; k <= 12; k += 3) {
      const double y = p.centre_px.y() + dir * k, x = p.centre_px.x() + dir * k * slope;
      if (y < 0.0 || y > h - 1.0 || x < 1.0 || x > w - 2.0) continue;
      ++seen;
      const int xi = static_cast<int>(std::lround(x)), yi = static_cast<int>(std::lround(y));
      if (img.ptr<std::uint8_t>(yi)[xi] < thresholds.threshold_at(xi, yi)) ++dark;
    }
    return seen >= 2 && dark == seen;
  };
  for (Line2& line : lines) {
    const BandPoint* top = nullptr;
    const BandPoint* bottom = nullptr;
    for (int i : line.inliers) {
      const BandPoint& p = scan.points[static_cast<std::size_t>(i)];
      if (!top || p.centre_px.y() < top->centre_px.y()) top = &p;
      if (!bottom || p.centre_px.y() > bottom->centre_px.y()) bottom = &p;
    }
    // Off a side border: the scan skips bands within a few pixels of it.
    auto at_side = [&](const BandPoint& p) {
      return p.centre_px.x() - 0.5 * p.width_px < margin + 6.0 || p.centre_px.x() + 0.5 * p.width_px > w - 1.0 - margin - 6.0;
    };
    line.top_open = !top || top->centre_px.y() < margin || at_side(*top);
    line.bottom_open = !bottom || bottom->centre_px.y() > h - 1.0 - margin || at_side(*bottom);
    line.top_soft = !line.top_open && dark_beyond(*top, line.b, -1.0);
    line.bottom_soft = !line.bottom_open && dark_beyond(*bottom, line.b, 1.0);
    for (auto [end, outer, dir] : {std::tuple{&line.core_top, top, -1.0}, std::tuple{&line.core_bottom, bottom, 1.0}}) {
      if (end->point < 0) continue;
      const BandPoint& p = scan.points[static_cast<std::size_t>(end->point)];
      if (&p == outer) {
        end->open = dir < 0.0 ? line.top_open : line.bottom_open;
        end->soft = dir < 0.0 ? line.top_soft : line.bottom_soft;
        continue;
      }
      end->open = (dir < 0.0 ? p.centre_px.y() < margin : p.centre_px.y() > h - 1.0 - margin) || at_side(p);
      end->soft = !end->open && dark_beyond(p, line.b, dir);
    }
  }
}

void PipeLocator::set_darkness(const BandScan& scan, std::vector<Line2>& lines) {
  // Against the brightest block within reach of each band point (the deck
  // around it), not the two pixels beside its edges: by parallax the two
  // cameras often see different things right beside the pipe, and a light
  // field (a floodlight, a low sun) lights the two images' bands differently.
  std::vector<float> v, c;
  for (Line2& line : lines) {
    v.clear();
    c.clear();
    for (int i : line.inliers) {
      const BandPoint& p = scan.points[static_cast<std::size_t>(i)];
      if (p.local_bg_dn > 0.0f) v.push_back(p.level_dn / p.local_bg_dn);
      c.push_back(p.level_dn / std::max(1e-3f, p.darkness) - p.level_dn);
    }
    if (!v.empty()) {
      line.darkness = median_of(v);
    }
    if (!c.empty()) {
      line.contrast_dn = median_of(c);
    }
  }
}

bool PipeLocator::width_along(const BandScan& scan, const Line2& line, double& w0, double& w1) {
  // Band width along the line, w = w0 + w1 y (it changes with depth down the image).
  double sy = 0, sw = 0, syy = 0, syw = 0;
  for (int i : line.inliers) {
    const BandPoint& p = scan.points[static_cast<std::size_t>(i)];
    sy += p.centre_px.y();
    sw += p.width_px;
    syy += p.centre_px.y() * p.centre_px.y();
    syw += p.centre_px.y() * p.width_px;
  }
  const double n = static_cast<double>(line.inliers.size());
  const double den = n * syy - sy * sy;
  if (n < 2 || std::abs(den) < 1e-9) return false;
  w1 = (n * syw - sy * sw) / den;
  w0 = (sw - w1 * sy) / n;
  return true;
}

void PipeLocator::edge_band_points(const Line2& line, const std::vector<EdgePoint>& edges, const cv::Mat& bad_img,
                                   double w0, double w1, const double (&gain)[2], std::vector<BandPoint>& out,
                                   std::vector<double>& hidden_step,
                                   const std::function<bool(const Vec2&)>* keep) const {
  out.clear();
  hidden_step.clear();
  const double margin = 20.0;
  for (const EdgePoint& e : edges) {
    const double y = e.edge_px.y();
    if (y < line.y_min - margin || y > line.y_max + margin) continue;
    const double f = line.y_max > line.y_min ? std::clamp((y - line.y_min) / (line.y_max - line.y_min), 0.0, 1.0) : 0.5;
    const double w = (w0 + w1 * y) * (gain[0] + f * (gain[1] - gain[0]));
    const Vec2 centre(e.edge_px.x() + 0.5 * e.dark_side * w, y);
    if (keep != nullptr && !(*keep)(centre)) continue;
    // The hidden edge: clutter level just outside it minus the pipe's just
    // inside; NaN where it lies beyond the image's border: nothing to see there.
    const int xh = static_cast<int>(std::lround(e.edge_px.x() + e.dark_side * w));
    double step = NAN;
    if (xh - 5 >= 0 && xh + 5 < bad_img.cols) {
      const std::uint8_t* row = bad_img.ptr<std::uint8_t>(static_cast<int>(y));
      step = 0.0;
      for (int k = 2; k <= 4; ++k) step += (row[xh + e.dark_side * k] - row[xh - e.dark_side * k]) / 3.0;
    }
    out.push_back({centre, w, 0.0f});
    hidden_step.push_back(step);
  }
}

bool PipeLocator::dark_along_axis(const cv::Mat& left, const cv::Mat& right, const BandScan& scan_left,
                                  const BandScan& scan_right, const LineFit& axis1, double level_share) const {
  // The fitted axis projected into both images every 2 cm along the pipe:
  // where it is in view, its centre and 3 px either side (inside any band of
  // this pipe) must be darker than the scan threshold, or at least
  // axis_dark_to_own_level of the way from the deck to the pipe's own level
  // (level_share of the deck, from the band of the image that shows it
  // whole): a light pipe beside darker stands lies above a threshold set
  // between the deck and the stands (a storm's pipe cut by the right
  // border: 30 of 122 samples below the threshold, 0.51 of the deck).
  const double k = cfg_.axis_dark_to_own_level;
  const double own_share = k > 0.0 && level_share > 0.0 ? 1.0 - k * (1.0 - level_share) : 0.0;  // of the deck
  int in_view = 0, dark = 0;
  const int W = model_.image.width, H = model_.image.height;
  for (double t = -4.0; t <= 4.0; t += 0.02) {
    const auto m = project_model(model_, axis1.point + t * axis1.direction);
    if (!m) continue;
    for (int side = 0; side < 2; ++side) {
      const Vec2& px = side == 0 ? m->first : m->second;
      const int x = static_cast<int>(std::lround(px.x()));
      const int y = static_cast<int>(std::lround(px.y()));
      if (x < 8 || x >= W - 8 || y < 0 || y >= H) continue;
      const std::uint8_t* row = (side == 0 ? left : right).ptr<std::uint8_t>(y);
      const BandScan& sc = side == 0 ? scan_left : scan_right;
      ++in_view;
      auto dark_at = [&](int xx) {
        return row[xx] < std::max<double>(sc.threshold_at(xx, y), own_share * sc.background_at(xx, y));
      };
      if (dark_at(x) && dark_at(x - 3) && dark_at(x + 3)) ++dark;
    }
  }
  return in_view >= 40 && dark >= 0.9 * in_view;
}

bool PipeLocator::evaluate(const std::vector<Vec2>& il, const std::vector<Vec2>& ir, const BandScan& scan_l,
                           const BandScan& scan_r, const Line2& ll, const Line2& lr, double theta1_rad, double plane_height_m,
                           int per_image, Candidate& out) const {
  // Quick rejections first: the two bands equally dark, and the line pair's
  // middle point a point of the region.
  if (ll.darkness > 0.0f && lr.darkness > 0.0f) {
    const double hi = std::max(ll.darkness, lr.darkness), lo = std::min(ll.darkness, lr.darkness);
    if (hi + cfg_.darkness_floor > cfg_.max_darkness_ratio * (lo + cfg_.darkness_floor)) {
      out.why = "bands of different darkness";
      return false;
    }
    out.dim_pair = hi > cfg_.max_darkness_ratio * lo;  // as dark only with the floor
  }
  {
    const double ym = 0.5 * (ll.y_min + ll.y_max);
    const Vec2 l(ll.a + ll.b * ym, ym);
    Vec2 r;
    Vec3 p;
    if (!meet(F_ * l.homogeneous(), lr.a, lr.b, r) || !triangulate_ideal(l, r, p) || !in_region(p)) {
      out.why = "outside the workspace";
      return false;
    }
  }
  // A pipe's end (or the edge of what hides it) lies on one epipolar line in
  // both images: closed band ends at different rows mean the two bands are
  // two different objects (vertical bands pair with anything along the
  // nearly horizontal epipolar lines, so this is what tells them apart).
  {
    auto end_gap = [&](double y_left) {
      const Vec2 l(ll.a + ll.b * y_left, y_left);
      Vec2 r;
      return meet(F_ * l.homogeneous(), lr.a, lr.b, r) ? r.y() : 1e9;
    };
    // An end that runs into something dark says nothing of where the pipe
    // ends: by parallax the two cameras see it run into different things, or
    // into one at different rows (an 88.9 mm pipe before a stand racked
    // behind it, issue 14). Only two clear ends must agree.
    auto differ = [&](bool open_l, bool open_r, bool soft_l, bool soft_r, double y_l, double y_r) {
      return !open_l && !open_r && !soft_l && !soft_r && std::abs(end_gap(y_l) - y_r) > cfg_.end_tolerance_px;
    };
    // ...as the outermost inliers or as the cores (a stray point past one
    // image's end does not part a pipe from itself).
    const bool top_differs = differ(ll.top_open, lr.top_open, ll.top_soft, lr.top_soft, ll.y_min, lr.y_min) &&
                             differ(ll.core_top.open, lr.core_top.open, ll.core_top.soft, lr.core_top.soft, ll.core_top.y, lr.core_top.y);
    const bool bottom_differs =
        differ(ll.bottom_open, lr.bottom_open, ll.bottom_soft, lr.bottom_soft, ll.y_max, lr.y_max) &&
        differ(ll.core_bottom.open, lr.core_bottom.open, ll.core_bottom.soft, lr.core_bottom.soft, ll.core_bottom.y, lr.core_bottom.y);
    if (top_differs || bottom_differs) {
      out.why = "band ends differ between the images";
      return false;
    }
  }
  std::vector<Vec3> pts;
  pts.reserve(ll.inliers.size() + lr.inliers.size());
  // Where each point came from, for the width checks: index into scan_l.points
  // for left points, -1 - index into scan_r.points for right points.
  std::vector<int> from_left;
  const double margin = 12.0;  // rows past a line's ends where the other image's point may still lie
  // The stereo points, after the quick rejections (most pairs end there):
  // each point of one image with the point of the other image's line on its
  // epipolar line, by the plane of that line (LineTriangulator), or through
  // the model's triangulation where it has none (affine, SDLT).
  const bool by_planes = by_planes_.ok();
  const Eigen::Vector4d plane_l = by_planes ? by_planes_.plane_of_line(CameraSide::left, ll.a, ll.b) : Eigen::Vector4d::Zero();
  const Eigen::Vector4d plane_r = by_planes ? by_planes_.plane_of_line(CameraSide::right, lr.a, lr.b) : Eigen::Vector4d::Zero();
  auto add = [&](const Vec2& l, const Vec2& r, int left_index) {
    Vec3 p;
    const bool met = !by_planes             ? triangulate_ideal(l, r, p)
                     : left_index >= 0 ? by_planes_.meet(CameraSide::left, l, plane_r, p)
                                       : by_planes_.meet(CameraSide::right, r, plane_l, p);
    if (!met) return;
    pts.push_back(p);
    from_left.push_back(left_index);
  };
  // At most about per_image stereo points per image (128 for the final fit:
  // it gains little from more, and each costs a triangulation; about 20 for
  // the coarse pass that turns most wrong pairs away cheaply). The point
  // counts required scale with it.
  const std::size_t stride_l = std::max<std::size_t>(1, ll.inliers.size() / static_cast<std::size_t>(per_image));
  const std::size_t stride_r = std::max<std::size_t>(1, lr.inliers.size() / static_cast<std::size_t>(per_image));
  const long min_points = std::max<long>(6, static_cast<long>(cfg_.min_3d_points) * std::min(per_image, kFinePoints) / kFinePoints);
  const bool coarse = per_image < kFinePoints;
  for (std::size_t k = 0; k < ll.inliers.size(); k += stride_l) {
    const int i = ll.inliers[k];
    const Vec2& l = il[static_cast<std::size_t>(i)];
    Vec2 r;
    if (!meet(F_ * l.homogeneous(), lr.a, lr.b, r)) continue;
    if (r.y() < lr.y_min - margin || r.y() > lr.y_max + margin) continue;
    add(l, r, i);
  }
  for (std::size_t k = 0; k < lr.inliers.size(); k += stride_r) {
    const int i = lr.inliers[k];
    const Vec2& r = ir[static_cast<std::size_t>(i)];
    Vec2 l;
    if (!meet(F_.transpose() * r.homogeneous(), ll.a, ll.b, l)) continue;
    if (l.y() < ll.y_min - margin || l.y() > ll.y_max + margin) continue;
    add(l, r, -1 - i);
  }
  out.total = static_cast<long>(pts.size());
  if (out.total < min_points) {
    out.why = "too few stereo points";
    return false;
  }

  // RANSAC over pairs of points, then total least squares on the inliers.
  XorShift rng{0xD1B54A32D192ED03ULL};
  const int n = static_cast<int>(pts.size());
  int best = 0;
  Vec3 best_p = Vec3::Zero(), best_d = Vec3::UnitY();
  const double tol2 = cfg_.inlier_3d_m * cfg_.inlier_3d_m;
  int needed = cfg_.ransac_iterations;
  // The inlier count over the points' coordinates apart (the same loop over
  // the Vec3s themselves made the default pair 4 % slower), without a
  // branch per point (which points are inliers is new on every frame): each
  // component of the cross product and its squared norm formed as Eigen
  // forms them ((c0^2 + c1^2) + c2^2), so that the count is the same.
  std::vector<double> qx(pts.size()), qy(pts.size()), qz(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    qx[i] = pts[i].x();
    qy[i] = pts[i].y();
    qz[i] = pts[i].z();
  }
  for (int it = 0; it < needed; ++it) {
    const Vec3& a = pts[static_cast<std::size_t>(rng.below(n))];
    const Vec3& b = pts[static_cast<std::size_t>(rng.below(n))];
    const Vec3 d = b - a;
    if (d.norm() < 0.2) continue;
    const Vec3 u = d.normalized();
    int count = 0;
    const double ax = a.x(), ay = a.y(), az = a.z(), ux = u.x(), uy = u.y(), uz = u.z();
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double dx = qx[i] - ax, dy = qy[i] - ay, dz = qz[i] - az;
      const double c0 = dy * uz - dz * uy, c1 = dz * ux - dx * uz, c2 = dx * uy - dy * ux;
      count += (c0 * c0 + c1 * c1) + c2 * c2 < tol2 ? 1 : 0;
    }
    if (count > best) {
      best = count;
      best_p = a;
      best_d = u;
      needed = std::min(needed, ransac_iterations_needed(static_cast<double>(best) / n));
    }
  }
  if (best < min_points) {
    out.why = "too few points on one 3-D line";
    return false;
  }
  std::vector<Vec3> inl;
  std::vector<int> inl_left;
  inl.reserve(static_cast<std::size_t>(best));
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if ((pts[i] - best_p).cross(best_d).norm() < cfg_.inlier_3d_m) {
      inl.push_back(pts[i]);
      inl_left.push_back(from_left[i]);
    }
  }
  out.axis1 = fit_line(inl, 0.05);
  if (!out.axis1.ok()) return false;
  out.inliers = static_cast<long>(inl.size());
  Vec3 axis = out.axis1.direction;
  // The pipe hangs: its axis points up in {0}, which is -y1.
  if (axis.y() > 0.0) axis = -axis;
  if (std::acos(std::clamp(-axis.y(), -1.0, 1.0)) > cfg_.max_tilt_rad) {
    out.why = "axis too far from vertical";
    return false;
  }

  // Diameter, in each image: measured band widths against the width a pipe
  // of the nominal diameter would have at the fitted depth, as the median
  // ratio. A left line paired with the wrong right line triangulates at a
  // wrong depth, which at least one of the two images then contradicts.
  std::vector<double> ratios[2];
  std::vector<double> along[2];  // each sample's place on the axis (m, upwards), for the taper
  const std::size_t stride = std::max<std::size_t>(1, inl.size() / 80);  // about 80 width samples are plenty for a median
  for (std::size_t i = 0; i < inl.size(); i += stride) {
    const int src = inl_left[i];
    const int side = src >= 0 ? 0 : 1;
    const double s = axis.dot(inl[i] - out.axis1.point);
    const Vec3 foot = out.axis1.point + axis * s;
    const double expected = expected_row_width(foot, axis, side == 0 ? ll.b : lr.b, side);
    const double measured = side == 0 ? scan_l.points[static_cast<std::size_t>(src)].width_px
                                      : scan_r.points[static_cast<std::size_t>(-1 - src)].width_px;
    if (expected > 0.0) {
      ratios[side].push_back(measured / expected);
      along[side].push_back(s);
    }
  }
  double ratio_sum = 0.0;
  double side_ratio[2] = {0.0, 0.0};
  bool size_ok = true;
  for (int side = 0; side < 2; ++side) {
    std::vector<double> r = ratios[side];  // reordered here; the taper needs them in order
    if (r.size() < 5) {
      out.why = "too few width samples";
      return false;
    }
    const double ratio = median_of(r);
    if (std::abs(ratio - 1.0) > (coarse ? 1.5 : 1.0) * cfg_.diameter_tolerance) size_ok = false;
    ratio_sum += ratio;
    side_ratio[side] = ratio;
  }
  out.diameter_m = 0.5 * ratio_sum * cfg_.pipe_diameter_m;
  // Both images measure the same pipe: a band that takes in a sliver of the
  // clutter behind it in one image is wider there, and its centre off.
  const bool same_in_both = std::abs(side_ratio[0] - side_ratio[1]) <= (coarse ? 1.5 : 1.0) * cfg_.max_width_ratio_gap;
  if (size_ok && !same_in_both) {
    out.why = kDiametersDiffer;
    return false;
  }
  // A cylinder's band keeps the width its depth predicts all along it: the
  // median absolute deviation of the width ratios, in each image. A line
  // fitted across parts of the band read differently (a patch read narrow, a
  // stand read with it) spreads them, and its slope is off (19-235 mm off
  // in the field scenarios). Not in the coarse pass: too few samples there.
  if (size_ok && !coarse) {
    for (int side = 0; side < 2; ++side) {
      std::vector<double> dev;
      dev.reserve(ratios[side].size());
      for (double q : ratios[side]) dev.push_back(std::abs(q - side_ratio[side]));
      if (median_of(dev) > cfg_.max_width_spread) {
        out.why = "the band's width is unsteady along the axis";
        return false;
      }
    }
  }
  // A stand of another size (the same diameter in both images, to within
  // the tolerance of each): not the pipe of this job, but worth naming when
  // it crosses the plane where pipes are presented.
  if (!size_ok) {
    out.why = kOtherDiameter;
    const bool one_size = std::abs(side_ratio[0] - side_ratio[1]) <= cfg_.diameter_tolerance * std::max(side_ratio[0], side_ratio[1]);
    if (!one_size) return false;
    const Vec3 d0 = torso_dir_to_base(theta1_rad, axis);
    const PlaneIntersection hit = intersect_plane_z(torso_to_base(theta1_rad, out.axis1.point), d0, plane_height_m, {0.05, 1e-6});
    out.other_size = hit.ok() && hit.point.x() >= cfg_.workspace_x0_m[0] && hit.point.x() <= cfg_.workspace_x0_m[1] &&
                     hit.point.y() >= cfg_.workspace_y0_m[0] && hit.point.y() <= cfg_.workspace_y0_m[1];
    if (out.other_size) out.axis_point0 = hit.point;
    return false;
  }
  out.consistent = true;  // a pipe of the right diameter, wherever it crosses the plane

  // {1} -> {0} (eq. 4-1) and Algorithm 4-1 with z0 = h0.
  out.axis_dir0 = torso_dir_to_base(theta1_rad, axis);
  const Vec3 p0 = torso_to_base(theta1_rad, out.axis1.point);
  const PlaneIntersection hit = intersect_plane_z(p0, out.axis_dir0, plane_height_m, {0.05, 1e-6});
  out.plane = hit.status;
  // The taper, only for a pipe that may be the result: its Theil-Sen
  // estimate takes the median of every pair's slope (up to some 32,000 pairs
  // for 128 points an image).
  if (!hit.ok()) {
    out.axis_point0 = p0;
    if (!coarse) out.taper_per_m = taper(ratios, along);
    return true;
  }
  out.grab_point_m = hit.point;
  out.axis_point0 = hit.point;
  // The fitted line's lateral standard error at the grab point: the point
  // noise over sqrt(n) at the points' centroid, growing with the distance of
  // the grab point from it along the axis (a pipe seen only above or below
  // the plane is extrapolated).
  {
    const Vec3& c = out.axis1.point;
    const Vec3& d = out.axis1.direction;
    double spread = 0.0;
    for (const Vec3& p : inl) spread += std::pow(d.dot(p - c), 2);
    const double tg = d.dot(base_to_torso(theta1_rad, hit.point) - c);
    const double n_in = static_cast<double>(inl.size());
    out.grab_sigma_m = out.axis1.rms_residual_m * std::sqrt(1.0 / n_in + tg * tg / std::max(spread, 1e-12));
  }
  // The grab point must be where pipes are presented (the workspace in {0}).
  const Vec3& g = hit.point;
  out.why = "grab point outside the workspace";
  const double slack = coarse ? 0.05 : 0.0;
  const bool inside = g.x() >= cfg_.workspace_x0_m[0] - slack && g.x() <= cfg_.workspace_x0_m[1] + slack &&
                      g.y() >= cfg_.workspace_y0_m[0] - slack && g.y() <= cfg_.workspace_y0_m[1] + slack;
  if (inside && !coarse) out.taper_per_m = taper(ratios, along);
  return inside;
}

PipeResult PipeLocator::locate(const cv::Mat& left_in, const cv::Mat& right_in, double theta1_rad,
                               double plane_height_m) const {
  const MonoImage left = to_mono8(left_in, model_.image);
  const MonoImage right = to_mono8(right_in, model_.image);
  for (const auto& [img, in, name] : {std::tuple{&left, &left_in, "left"}, std::tuple{&right, &right_in, "right"}}) {
    if (img->ok()) continue;
    std::string why = std::string(name) + " image: " + to_string(img->status);
    if (img->status == ImageStatus::wrong_size) {
      why = std::string(name) + " image: " + std::to_string(in->cols) + "x" + std::to_string(in->rows) +
            " px, the model is calibrated for " + std::to_string(model_.image.width) + "x" +
            std::to_string(model_.image.height) + " px";
    }
    return refuse(PipeStatus::bad_image, why);
  }

  // An overexposed frame (ExposureLimits::max_saturated) is still searched:
  // a sunlit deck clipped white leaves a dark pipe plainer than ever, and the
  // band, diameter and stereo checks hold there as anywhere. Without a pipe
  // (no band, no band pair) the exposure is the reason given, the search's
  // after it; a pipe of another size or too weakly supported stays named.
  int overexposed = -1;  // the first image judged overexposed, if any
  PipeResult r = search(left.gray, right.gray, theta1_rad, plane_height_m, overexposed);
  if (overexposed >= 0 && (r.status == PipeStatus::no_band || r.status == PipeStatus::no_stereo_match)) {
    r.reason = std::string(overexposed == 0 ? "left" : "right") + " camera: " + to_string(ExposureVerdict::overexposed) +
               " (" + r.reason + ")";
    r.status = PipeStatus::overexposed;
  }
  return r;
}

PipeResult PipeLocator::search(const cv::Mat& left, const cv::Mat& right, double theta1_rad, double plane_height_m,
                               int& overexposed) const {
  const PipeResult r = locate_in(left, right, theta1_rad, plane_height_m, false, cfg_.scan, EdgeFallback::all, overexposed);
  const bool no_pipe = r.status == PipeStatus::no_band || r.status == PipeStatus::no_stereo_match;
  // No pipe: a light one beside darker clutter? (PipeLocatorConfig::light_pass_drop_share)
  // Also after a pipe of another size: a light pipe's band split at its
  // shading reads narrower, a pipe of some 84 % of the job's diameter, where
  // the light pass reads it whole. The size is still named when the light
  // pass finds no pipe of the job's.
  if ((no_pipe || r.status == PipeStatus::low_confidence || r.status == PipeStatus::wrong_diameter) &&
      cfg_.light_pass_drop_share < 1.0) {
    BandScanConfig light = cfg_.scan;
    light.max_drop_share = std::min(light.max_drop_share, cfg_.light_pass_drop_share);
    PipeResult l = locate_in(left, right, theta1_rad, plane_height_m, false, light, EdgeFallback::border_only, overexposed);
    if (l.status == PipeStatus::found) return l;
  }
  // No pipe of the job's size: is one of another size there? A second scan
  // with the band widths of the neighbouring sizes, only on frames without
  // the pipe, so that a stand of another size is named, not missed.
  if (no_pipe) {
    PipeResult other = locate_in(left, right, theta1_rad, plane_height_m, true, cfg_.scan, EdgeFallback::all, overexposed);
    if (other.status == PipeStatus::wrong_diameter) return other;
  }
  return r;
}

PipeResult PipeLocator::locate_in(const cv::Mat& left_gray, const cv::Mat& right_gray, double theta1_rad,
                                  double plane_height_m, bool size_search, const BandScanConfig& scan,
                                  EdgeFallback single_edges, int& overexposed) const {
  BandScan scans[2];
  const char* names[2] = {"left", "right"};
  const cv::Mat* imgs[2] = {&left_gray, &right_gray};
  const WidthTable* tables[2] = {size_search ? &wide_left_ : &widths_left_, size_search ? &wide_right_ : &widths_right_};
  for (int s = 0; s < 2; ++s) {
    scan_dark_bands(*imgs[s], *tables[s], scan, scans[s], /*defer_splits=*/true);
    const ExposureVerdict v = scans[s].exposure;
    if (v == ExposureVerdict::overexposed && overexposed < 0) overexposed = s;
    if (v != ExposureVerdict::ok && v != ExposureVerdict::overexposed) {  // black, or nothing to see
      const PipeStatus st = v == ExposureVerdict::too_dark ? PipeStatus::camera_black : PipeStatus::no_contrast;
      PipeResult r = refuse(st, std::string(names[s]) + " camera: " + to_string(v));
      for (int k = 0; k <= s; ++k) r.exposure[k] = exposure_state(scans[k].stats);
      return r;
    }
  }
  // Runs read two ways (BandReading): the whole reading first, which a
  // light pipe's steep shading needs; when its band pairs give no pipe, the
  // split one, which a pipe beside a dark seam or bar needs, with the
  // single-edge fallback after it. The fallback never runs on the whole
  // reading: a band read whole over a seam is no band pair, and its edge
  // would stand in for the pipe the split reading finds.
  // The scans defer the split reading of runs read whole
  // (BandScan::deferred): as they stand they are the whole reading, and the
  // splits are taken only when that gives no pipe.
  const bool two_ways = any_deferred_split(*imgs[0], *tables[0], scan, scans[0]) ||
                        any_deferred_split(*imgs[1], *tables[1], scan, scans[1]);
  if (!two_ways) {
    for (int s = 0; s < 2; ++s) complete_splits(*imgs[s], *tables[s], scan, scans[s]);
    return locate_scans(scans, imgs, theta1_rad, plane_height_m, single_edges, 0.0);
  }
  PipeResult whole = locate_scans(scans, imgs, theta1_rad, plane_height_m, EdgeFallback::none, cfg_.min_whole_line_density);
  // Two pipes read whole stay two pipes: the split reading may cut one of
  // their bands at a stand behind it (then no band, or a bent one) and find
  // the other alone (the independent set's second pipe beside the first).
  if (whole.status == PipeStatus::found || whole.status == PipeStatus::ambiguous) return whole;
  BandScan reading[2];
  for (int s = 0; s < 2; ++s) {
    complete_splits(*imgs[s], *tables[s], scan, scans[s]);
    select_reading(scans[s], BandReading::split, reading[s]);
  }
  PipeResult split = locate_scans(reading, imgs, theta1_rad, plane_height_m, single_edges, cfg_.min_split_line_density);
  if (split.status == PipeStatus::found || (split.status == PipeStatus::wrong_diameter && whole.status != PipeStatus::wrong_diameter))
    return split;
  // A pipe the split reading saw but could not pin down says more than the
  // whole reading's "no band pair": the technician sees that a pipe is
  // there and how weak its axis is. Of two weak readings, the stronger.
  const bool whole_none = whole.status == PipeStatus::no_band || whole.status == PipeStatus::no_stereo_match;
  const bool whole_weaker = whole.status == PipeStatus::low_confidence && split.confidence > whole.confidence;
  if (split.status == PipeStatus::low_confidence && (whole_none || whole_weaker)) return split;
  return whole;
}

PipeResult PipeLocator::locate_scans(const BandScan (&scans)[2], const cv::Mat* const (&imgs)[2], double theta1_rad,
                                     double plane_height_m, EdgeFallback single_edges, double min_line_density) const {
  const char* names[2] = {"left", "right"};
  std::vector<Vec2> ideal[2];
  std::vector<Line2> lines[2];
  for (int s = 0; s < 2; ++s) {
    const CameraSide side = s == 0 ? CameraSide::left : CameraSide::right;
    ideal[s].reserve(scans[s].points.size());
    for (const BandPoint& p : scans[s].points) ideal[s].push_back(undistort_observed(model_, side, p.centre_px));
    fit_lines(ideal[s], lines[s], cfg_.max_lines_per_image, min_line_density);
    for (Line2& l : lines[s]) l.width_px = median_width(scans[s], l.inliers);
    mark_open_ends(scans[s], *imgs[s], scans[s], lines[s]);
    set_darkness(scans[s], lines[s]);
  }
  PipeResult result;
  result.band_points_left = static_cast<int>(scans[0].points.size());
  result.band_points_right = static_cast<int>(scans[1].points.size());
  // Image quality, whatever the outcome: the exposure state of each camera
  // and the contrast of the clearest band of each image (the lower of the two).
  for (int s = 0; s < 2; ++s) {
    result.exposure[s] = exposure_state(scans[s].stats);
    float best = 0.0f;
    for (const Line2& l : lines[s]) best = std::max(best, l.contrast_dn);
    result.contrast_dn = s == 0 ? best : std::min(result.contrast_dn, best);
  }
  auto with_quality = [&](PipeResult r) {
    r.band_points_left = result.band_points_left;
    r.band_points_right = result.band_points_right;
    r.exposure = result.exposure;
    r.contrast_dn = result.contrast_dn;
    r.stands_m = result.stands_m;
    return r;
  };
  auto no_band = [&](int s) {
    return with_quality(
        refuse(PipeStatus::no_band, std::string("no dark band of the pipe's width in the ") + names[s] + " image"));
  };
  for (int s = 0; s < 2; ++s) {
    if (lines[s].empty()) return no_band(s);
  }

  std::vector<Candidate> found;
  Candidate other;  // the best supported stand of another diameter in the workspace
  std::string rejected;
  std::vector<Candidate> objects;  // every band pair that is a pipe in view, for the uniqueness check
  std::vector<Candidate> sized;    // ...and every one that is a pipe of another size in the workspace
  // Why each band pair was refused (left line, right line), for the fallback.
  std::vector<std::vector<const char*>> pair_why(lines[0].size(), std::vector<const char*>(lines[1].size(), ""));
  auto consider_with = [&](const std::vector<Vec2>& il, const std::vector<Vec2>& ir, const BandScan& sl,
                           const BandScan& sr, const Line2& ll, const Line2& lr, int li, int ri, bool from_edges) {
    Candidate c;
    c.left_line = li;
    c.right_line = ri;
    // A pipe's band is straight: a line whose points bend away from it in
    // parts is two objects in line with each other read as one (a pipe and
    // the stand it crosses or merges with), and the pipe's axis from it is
    // a compromise between the two (up to 34 mm off in the field scenarios).
    const double px_cap = cfg_.max_line_bend_px * std::max(1.0, model_.image.width / 640.0);
    const bool bent = ll.bend_px > std::min(px_cap, cfg_.max_line_bend * ll.width_px) ||
                      lr.bend_px > std::min(px_cap, cfg_.max_line_bend * lr.width_px);
    if (bent) c.why = "a band is not straight (two objects in line)";
    // The coarse pass, with its tolerances widened for its few points, only
    // turns away pairs that are clearly not one pipe; a pipe it finds in the
    // (widened) workspace is decided by the fine pass. A pipe outside keeps
    // the coarse result: the uniqueness check below needs only its rough
    // place, and the wider tolerances make that check refuse more, not less.
    bool ok = !bent && evaluate(il, ir, sl, sr, ll, lr, theta1_rad, plane_height_m, kCoarsePoints, c);
    if (ok) {
      c = Candidate{};
      c.left_line = li;
      c.right_line = ri;
      ok = evaluate(il, ir, sl, sr, ll, lr, theta1_rad, plane_height_m, kFinePoints, c);
    }
    if (!from_edges && li >= 0 && ri >= 0) pair_why[static_cast<std::size_t>(li)][static_cast<std::size_t>(ri)] = c.why;
    if (c.consistent && !from_edges) objects.push_back(c);
    if (ok && from_edges && !dark_along_axis(*imgs[0], *imgs[1], scans[0], scans[1], c.axis1, std::max(ll.darkness, lr.darkness))) {
      ok = false;
      c.why = "the pixels along the axis are not pipe-dark in both images";
    }
    if (!ok && c.other_size && c.inliers > other.inliers) other = c;
    if (!ok && c.other_size && !from_edges) sized.push_back(c);
    if (ok) {
      c.edges = {band_edges_of(sl, ll.inliers), band_edges_of(sr, lr.inliers)};
      found.push_back(c);
    } else if (rejected.find(c.why) == std::string::npos) {
      rejected += std::string(rejected.empty() ? "" : ", ") + c.why;
    }
  };
  for (std::size_t i = 0; i < lines[0].size(); ++i) {
    for (std::size_t j = 0; j < lines[1].size(); ++j) {
      consider_with(ideal[0], ideal[1], scans[0], scans[1], lines[0][i], lines[1][j], static_cast<int>(i),
                    static_cast<int>(j), false);
    }
  }
  // The stands of the configured diameter that cross the plane outside the
  // workspace, one per place (phantom pairings of two stands can add a
  // place that holds none; the page draws them as seen, not as known).
  std::vector<Vec3> stands;
  for (const Candidate& o : objects) {
    if (o.plane != PlaneIntersectionStatus::ok) continue;
    const Vec3& g = o.axis_point0;
    const bool inside = g.x() >= cfg_.workspace_x0_m[0] && g.x() <= cfg_.workspace_x0_m[1] &&
                        g.y() >= cfg_.workspace_y0_m[0] && g.y() <= cfg_.workspace_y0_m[1];
    if (inside) continue;
    const bool near_one = std::any_of(stands.begin(), stands.end(), [&](const Vec3& s) { return (s - g).norm() < 0.05; });
    if (!near_one) stands.push_back(g);
  }
  result.stands_m = stands;
  // A line that runs inside the band of another over most of its rows is a
  // reading of the same dark run (the split reading of a whole one, or the
  // other way round): one object, read twice.
  auto same_lines = [](const Line2& a, const Line2& b) {
    const double y0 = std::max(a.y_min, b.y_min), y1 = std::min(a.y_max, b.y_max);
    if (!(y1 - y0 >= 0.5 * (a.y_max - a.y_min))) return false;
    if (b.inliers.empty()) return false;
    const double half = 0.5 * b.width_px;
    for (double f : {0.25, 0.5, 0.75}) {
      const double y = y0 + f * (y1 - y0);
      if (std::abs((a.a + a.b * y) - (b.a + b.b * y)) > half) return false;
    }
    return true;
  };
  auto same_run = [&](int s, int ai, int bi) {
    return ai >= 0 && bi >= 0 && same_lines(lines[s][static_cast<std::size_t>(ai)], lines[s][static_cast<std::size_t>(bi)]);
  };
  // Vertical bands pair with anything along the near-horizontal epipolar
  // lines: a band that makes a pipe of the right diameter with two different
  // bands of the other image is explained twice, and its pairing in the
  // workspace may be the phantom. Such a candidate is refused.
  // A band that makes a pipe of another size in the workspace with another
  // band counts too: a stand of the job's size beside a pipe of another
  // size pairs with the latter's band into a phantom of the job's size.
  auto explained_twice = [&](const Candidate& c) {
    for (const Candidate& o : objects) {
      const bool shares = (o.left_line == c.left_line) != (o.right_line == c.right_line);
      if (shares && (o.axis_point0 - c.axis_point0).norm() > cfg_.ambiguity_m) return true;
    }
    // Two sizes from one band: the two pairings lie along that band's rays,
    // a few centimetres apart (a pipe's variants of one band, a few mm). A
    // pairing whose bands are as dark only with the darkness floor added
    // does not count against the pipe: the floor lets dim bands pair, and
    // with it a pipe's band paired with a part of itself read apart (64-65 mm
    // of a 73 mm pipe) took 3 of the default world's 500 poses (issue 14).
    // Nor does a pairing whose other band covers clearly fewer of the shared
    // band's rows than the pipe's own does: the shared band paired with a
    // stand that ends part way down it (the independent set's A25_1: a pipe
    // read whole from top to bottom in both images, 0.1 mm off, and its left
    // band paired with a stand's band over 60 % of its rows, 62 mm).
    auto covered = [&](int side, int shared, int partner) {
      const Line2& a = lines[side][static_cast<std::size_t>(shared)];
      const Line2& b = lines[1 - side][static_cast<std::size_t>(partner)];
      const double span = a.y_max - a.y_min;
      return span > 0.0 ? std::max(0.0, std::min(a.y_max, b.y_max) - std::max(a.y_min, b.y_min)) / span : 0.0;
    };
    for (const Candidate& o : sized) {
      const bool shares = (o.left_line == c.left_line) != (o.right_line == c.right_line);
      if (shares && c.left_line >= 0 && c.right_line >= 0 && o.left_line >= 0 && o.right_line >= 0) {
        const int side = o.left_line == c.left_line ? 0 : 1;
        const int shared = side == 0 ? c.left_line : c.right_line;
        const double own = covered(side, shared, side == 0 ? c.right_line : c.left_line);
        const double theirs = covered(side, shared, side == 0 ? o.right_line : o.left_line);
        if (theirs + cfg_.other_size_cover_gap < own) continue;
      }
      if (shares && !o.dim_pair && (o.axis_point0 - c.axis_point0).norm() > cfg_.other_size_ambiguity_m) return true;
      // Parts of the two bands of a wider pipe of another size (their split
      // readings) pair into a pipe narrower than it: the same object.
      if (o.diameter_m > c.diameter_m && o.left_line != c.left_line && o.right_line != c.right_line &&
          same_run(0, c.left_line, o.left_line) && same_run(1, c.right_line, o.right_line))
        return true;
    }
    return false;
  };
  {
    const std::size_t before = found.size();
    found.erase(std::remove_if(found.begin(), found.end(), explained_twice), found.end());
    if (found.size() < before) rejected += std::string(rejected.empty() ? "" : ", ") + "a band pairs with two bands";
  }
  // No band pair is the pipe: in one image it may show one good edge only,
  // its other edge against clutter that is dark too (a run too wide to be a
  // band) or off the border. Its centre there is that edge moved by half the
  // width the other image measures at the same rows (parallel optical axes:
  // equal depth, equal width; thesis 4.2.1). The hidden edge must still show
  // as a step from the darker pipe to the lighter clutter on average (else
  // the edge may be the clutter's own, and the pair a phantom), the axis must
  // be pipe-dark in both images, and the pair goes through the same checks.
  // Nothing is built beside the band of a pipe of another size in the
  // workspace, in either image: from the single edges of that band (its
  // parts, read separately) the fallback made phantoms of the job's size.
  // Elsewhere in the image such a pipe says nothing: a pipe of the job's
  // size cut by the border is found beside a stand of another size.
  // Whether two centre lines of one image come within their half widths
  // (and a few pixels) of each other on their common rows.
  auto beside = [](const Line2& p, double wp, const Line2& q, double wq) {
    const double y0 = std::max(p.y_min, q.y_min), y1 = std::min(p.y_max, q.y_max);
    if (!(y1 >= y0)) return false;
    const double reach = 0.5 * (wp + wq) + 4.0;
    for (double f : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      const double y = y0 + f * (y1 - y0);
      if (std::abs((p.a + p.b * y) - (q.a + q.b * y)) <= reach) return true;
    }
    return false;
  };
  auto beside_other_size = [&](int s, const Line2& l) {
    for (const Candidate& o : sized) {
      const int oi = s == 0 ? o.left_line : o.right_line;
      if (oi < 0) continue;
      const Line2& lo = lines[s][static_cast<std::size_t>(oi)];
      if (beside(l, l.width_px, lo, lo.width_px)) return true;
    }
    return false;
  };
  if (found.empty() && single_edges != EdgeFallback::none) {
    for (int good = 0; good < 2; ++good) {
      const int bad = 1 - good;
      const CameraSide bad_side = bad == 0 ? CameraSide::left : CameraSide::right;
      for (std::size_t gi = 0; gi < lines[good].size(); ++gi) {
        const Line2& lg = lines[good][gi];
        auto uses = [&](const Candidate& o) { return (good == 0 ? o.left_line : o.right_line) == static_cast<int>(gi); };
        const bool taken = std::any_of(objects.begin(), objects.end(), uses) || std::any_of(sized.begin(), sized.end(), uses);
        if (taken) continue;  // explained by a pipe (of this size or another) with a band of the other image
        if (beside_other_size(good, lg)) continue;
        // Where the other image can see this pipe: the width gives its depth
        // (thesis 4.2.1), the depth its place in the other image, to within
        // twice the width's tolerance (near_end .. far_end at the line's top
        // and bottom rows); and the model gives its width there (gain: equal
        // widths only for parallel optical axes and a pipe square to them).
        double w0 = 0.0, w1 = 0.0;
        if (!width_along(scans[good], lg, w0, w1)) continue;
        Vec2 near_end[2], far_end[2];
        double gain[2] = {1.0, 1.0};
        bool predicted = true;
        for (int e = 0; e < 2 && predicted; ++e) {
          const double y = e == 0 ? lg.y_min : lg.y_max;
          const Vec2 g(lg.a + lg.b * y, y);
          const double w = w0 + w1 * y;
          const double t = 2.0 * cfg_.width_tolerance;
          double w_other = 0.0;
          Vec2 centre;
          predicted = seen_in_other(good, g, w, 1.0 - t, near_end[e], nullptr) &&
                      seen_in_other(good, g, w, 1.0 + t, far_end[e], nullptr) &&
                      seen_in_other(good, g, w, 1.0, centre, &w_other);
          if (predicted) gain[e] = w_other / w;
        }
        // A pipe cut by the border of the other image: on most of the rows
        // where its one edge shows in that window, its hidden edge lies
        // beyond the border. Then only the window is read, with the model's
        // widths, and with the band points where the pipe comes fully into
        // view; without the window the edges of every stand along the rows
        // compete with the pipe's one edge for the two lines fitted, and the
        // pipe lost (2 poses in 100 of nearly every field condition).
        // Otherwise every edge along the rows is read with the good image's
        // widths: the window there let phantoms of faint pipes through.
        BandScan pseudo;
        std::vector<double> hidden_step;
        std::vector<Vec2> ideal_b;
        bool cut_by_border = false;
        // Whether q is inside the window (widened by `more` px, and by as many
        // rows as the window's ends move over that).
        auto in_window = [&](const Vec2& q, double& f, double more) {
          const double span = lg.y_max - lg.y_min;
          auto edge_at = [&](double yy, double& lo, double& hi) {
            const double ff = span > 0.0 ? std::clamp((yy - lg.y_min) / span, 0.0, 1.0) : 0.5;
            const double xn = near_end[0].x() + ff * (near_end[1].x() - near_end[0].x());
            const double xf = far_end[0].x() + ff * (far_end[1].x() - far_end[0].x());
            lo = std::min(xn, xf);
            hi = std::max(xn, xf);
            return ff;
          };
          double lo = 0.0, hi = 0.0;
          f = edge_at(q.y(), lo, hi);
          if (more > 0.0) {
            for (double dy : {-more, more}) {
              double l2 = 0.0, h2 = 0.0;
              (void)edge_at(q.y() + dy, l2, h2);
              lo = std::min(lo, l2);
              hi = std::max(hi, h2);
            }
          }
          return q.x() >= lo - 4.0 - more && q.x() <= hi + 4.0 + more;
        };
        // The one-edge points in the window; true when the pipe is cut by the border.
        auto read_window = [&](const double (&g)[2]) {
          // Most edges lie far from the window: told by the observed pixel,
          // before their hidden edge is read or they are undistorted.
          const double slack = max_distortion_px_[bad];
          const std::function<bool(const Vec2&)> near = [&](const Vec2& o) {
            const bool sampled = o.x() > -100.0 && o.x() < model_.image.width + 100.0 && o.y() > -100.0 &&
                                 o.y() < model_.image.height + 100.0;
            double f = 0.0;
            return !sampled || in_window(o, f, slack);
          };
          edge_band_points(lg, scans[bad].edges, *imgs[bad], w0, w1, g, pseudo.points, hidden_step, &near);
          ideal_b.clear();
          std::size_t kept = 0, beyond = 0;
          for (std::size_t i = 0; i < pseudo.points.size(); ++i) {
            const Vec2& o = pseudo.points[i].centre_px;
            double f = 0.0;
            const Vec2 q = undistort_observed(model_, bad_side, o);
            if (!in_window(q, f, 0.0)) continue;
            pseudo.points[kept] = pseudo.points[i];
            hidden_step[kept] = hidden_step[i];
            beyond += std::isnan(hidden_step[i]) ? 1 : 0;
            ++kept;
            ideal_b.push_back(q);
          }
          pseudo.points.resize(kept);
          hidden_step.resize(kept);
          return 2 * beyond >= kept && 2 * static_cast<int>(beyond) >= cfg_.min_line_points;
        };
        if (predicted && read_window(gain)) {
          cut_by_border = true;
          std::vector<std::size_t> bands;
          std::vector<double> scale;  // measured over predicted width, of the band points
          for (std::size_t i = 0; i < scans[bad].points.size(); ++i) {
            const BandPoint& p = scans[bad].points[i];
            double f = 0.0;
            if (!in_window(ideal[bad][i], f, 0.0)) continue;
            const double w = (w0 + w1 * p.centre_px.y()) * (gain[0] + f * (gain[1] - gain[0]));
            if (std::abs(p.width_px - w) > cfg_.width_tolerance * w + 1.0) continue;
            bands.push_back(i);
            scale.push_back(p.width_px / w);
          }
          // Where the band shows whole, its width says how far the model's
          // prediction is off; the one-edge points are moved by half of it.
          if (scale.size() >= 5) {
            const double k = median_of(scale);
            const double scaled[2] = {gain[0] * k, gain[1] * k};
            (void)read_window(scaled);
          }
          for (std::size_t i : bands) {
            pseudo.points.push_back(scans[bad].points[i]);
            hidden_step.push_back(INFINITY);  // both edges seen: no hidden one
            ideal_b.push_back(ideal[bad][i]);
          }
        }
        if (!cut_by_border && single_edges == EdgeFallback::border_only) continue;
        if (!cut_by_border) {
          const double same[2] = {1.0, 1.0};  // parallel optical axes: equal depth, equal width
          edge_band_points(lg, scans[bad].edges, *imgs[bad], w0, w1, same, pseudo.points, hidden_step);
          ideal_b.clear();
          ideal_b.reserve(pseudo.points.size());
          for (const BandPoint& p : pseudo.points) ideal_b.push_back(undistort_observed(model_, bad_side, p.centre_px));
          for (double& h : hidden_step) h = std::isnan(h) ? 0.0 : h;  // no step seen beyond the border
        }
        std::vector<Line2> lb;
        // The hidden pipe beside this one band: one or two lines at most.
        fit_lines(ideal_b, lb, 2);
        for (Line2& l2 : lb) l2.width_px = median_width(pseudo, l2.inliers);
        mark_open_ends(pseudo, *imgs[bad], scans[bad], lb);
        for (const Line2& l2 : lb) {
          if (beside_other_size(bad, l2)) continue;
          // One edge of a band this image shows whole, whose pair with the
          // good band measured another diameter: read from one edge, its
          // width is the model's and the mismatch is hidden (a blurred band
          // made a pipe 40 mm off that way).
          bool judged = false;
          for (std::size_t bi = 0; bi < lines[bad].size() && !judged; ++bi) {
            const std::string_view why = good == 0 ? pair_why[gi][bi] : pair_why[bi][gi];
            judged = (why == kOtherDiameter || why == kDiametersDiffer) && same_lines(l2, lines[bad][bi]);
          }
          if (judged) continue;
          // The mean step over the rows where the hidden edge is in the
          // image; a line whose hidden edge lies beyond the border on most
          // of its rows is a pipe cut by the border, which hides that edge
          // (beyond the border is NaN for a pipe cut by it, else no step).
          double step = 0.0;
          std::size_t seen = 0, single = 0;
          for (int i : l2.inliers) {
            const double h = hidden_step[static_cast<std::size_t>(i)];
            if (std::isinf(h)) continue;  // a band point
            ++single;
            if (std::isnan(h)) continue;  // beyond the border
            step += h;
            ++seen;
          }
          // Mostly band points: a band the pairs above have had already.
          if (4 * single < l2.inliers.size()) continue;
          if (4 * seen < single) step = cfg_.min_hidden_step_dn * static_cast<double>(seen);
          if (step < cfg_.min_hidden_step_dn * static_cast<double>(seen)) {
            if (rejected.find("hidden edge") == std::string::npos) {
              rejected += std::string(rejected.empty() ? "" : ", ") + "no hidden edge behind a single-edge band";
            }
            continue;
          }
          if (good == 0) {
            consider_with(ideal[0], ideal_b, scans[0], pseudo, lg, l2, -1, -1, true);
          } else {
            consider_with(ideal_b, ideal[1], pseudo, scans[1], l2, lg, -1, -1, true);
          }
        }
      }
    }
  }
  if (found.empty() && other.other_size) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "no pipe of %.1f mm: the pipe in the workspace measures %.1f mm (%ld points)",
                  cfg_.pipe_diameter_m * 1e3, other.diameter_m * 1e3, other.inliers);
    PipeResult r = with_quality(refuse(PipeStatus::wrong_diameter, buf));
    r.diameter_m = other.diameter_m;
    return r;
  }
  if (found.empty()) {
    return with_quality(refuse(PipeStatus::no_stereo_match,
                               std::string(to_string(PipeStatus::no_stereo_match)) + " (" + rejected + ")"));
  }
  std::sort(found.begin(), found.end(), [](const Candidate& a, const Candidate& b) { return a.inliers > b.inliers; });
  const Candidate& c = found.front();
  // A pipe of another size in the workspace is no rival: the workspace box
  // is drawn with a margin, and a stand racked at its edge (or pulled into
  // it by a knocked camera) would refuse every frame (the independent set's
  // B23_0: an 88.9 mm stand 3 cm inside a box of +-0.75 m).
  for (std::size_t i = 1; i < found.size(); ++i) {
    const Candidate& o = found[i];
    if ((o.axis_point0 - c.axis_point0).norm() > cfg_.ambiguity_m &&
        static_cast<double>(o.inliers) >= cfg_.rival_support * static_cast<double>(c.inliers)) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "%s: (%.3f, %.3f) d %.3f n %ld and (%.3f, %.3f) d %.3f n %ld", to_string(PipeStatus::ambiguous),
                    c.axis_point0.x(), c.axis_point0.y(), c.diameter_m, c.inliers, o.axis_point0.x(), o.axis_point0.y(),
                    o.diameter_m, o.inliers);
      return with_quality(refuse(PipeStatus::ambiguous, buf));
    }
  }
  {
    // The found pipe's own contrast, the lower of its two images.
    auto line_contrast = [&](int s, int li) {
      return li >= 0 && li < static_cast<int>(lines[s].size()) ? lines[s][static_cast<std::size_t>(li)].contrast_dn : -1.0f;
    };
    const float cl = line_contrast(0, c.left_line), cr = line_contrast(1, c.right_line);
    if (cl >= 0.0f && cr >= 0.0f) result.contrast_dn = std::min(cl, cr);
    else if (cl >= 0.0f || cr >= 0.0f) result.contrast_dn = std::max(cl, cr);
  }
  result.band_edges = c.edges;
  result.axis_direction = c.axis_dir0;
  result.axis_point_m = c.axis_point0;
  result.points = c.inliers;
  result.rms_residual_m = c.axis1.rms_residual_m;
  result.diameter_m = c.diameter_m;
  result.taper_per_m = c.taper_per_m;
  if (c.plane != PlaneIntersectionStatus::ok) {
    result.status = PipeStatus::parallel_to_plane;
    result.reason = to_string(PipeStatus::parallel_to_plane);
    return result;
  }
  result.grab_point_m = c.grab_point_m;
  // Confidence: the share of triangulated points on the axis, how many there
  // are (100 or more is a well-supported line), and how well the grab point
  // is pinned: the axis' standard error there against a 0.5 mm scale (a clean
  // detection: well under 0.2 mm; the point noise and the extrapolation of a
  // pipe seen on one side of the plane only both enter through it).
  const double share = static_cast<double>(c.inliers) / std::max<long>(1, c.total);
  const double support = std::min(1.0, static_cast<double>(c.inliers) / 100.0);
  const double pinned = 1.0 / (1.0 + std::pow(c.grab_sigma_m / 0.0005, 2));
  result.confidence = share * support * pinned;
  if (result.confidence < cfg_.min_confidence) {
    result.status = PipeStatus::low_confidence;
    char buf[96];
    // Cut, not rounded, to two places: 0.597 against the 0.6 needed reads
    // 0.59, never the threshold itself.
    std::snprintf(buf, sizeof buf, "%s (confidence %.2f)", to_string(PipeStatus::low_confidence),
                  std::floor(result.confidence * 100.0) / 100.0);
    result.reason = buf;
    return result;
  }
  result.status = PipeStatus::found;
  return result;
}

}  // namespace tdh::vision
