#include "tdh/vision/gripper_marker.hpp"

#include "tdh/vision/calibration.hpp"
#include "tdh/vision/triangulation.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <array>
#include <tuple>
#include <cmath>
#include <cstdio>
#include <vector>

namespace tdh::vision {

const char* to_string(MarkerStatus s) {
  switch (s) {
    case MarkerStatus::ok: return "ok";
    case MarkerStatus::no_prediction: return "no prediction (behind a camera by the model)";
    case MarkerStatus::outside_image: return "predicted outside the image";
    case MarkerStatus::behind_pipe: return "behind the pipe";
    case MarkerStatus::not_visible: return "not visible near its prediction";
    case MarkerStatus::ambiguous: return "ambiguous (several bright blobs near its prediction)";
    case MarkerStatus::unlike: return "not the same LED in both images";
  }
  return "unknown";
}

Vec3 marker_offset_base(const Joints& q, const MarkerOffset& o) {
  // The gripper arm's horizontal direction from the theta3 joint to the
  // gripper point: a3 (cos(t1 - t3), sin(t1 - t3)) by the FK of kinematics.hpp.
  const double a = q.theta1_rad - q.theta3_rad;
  const Vec3 along(std::cos(a), std::sin(a), 0.0);
  const Vec3 side(-along.y(), along.x(), 0.0);
  return o.along_m * along + o.side_m * side + Vec3(0.0, 0.0, o.up_m);
}

Vec3 nominal_marker_point(const TdhGeometry& geom, const Joints& q, const MarkerOffset& offset) {
  return forward(geom, q) + marker_offset_base(q, offset);
}

Vec3 model_marker_point(const StereoModel& model, const TdhGeometry& geom, const Joints& q,
                        const MarkerOffset& offset) {
  CalibrationSample s;
  s.p0 = nominal_marker_point(geom, q, offset);
  s.theta1_rad = q.theta1_rad;
  s.d2_m = q.d2_m;
  return reference_position(s, model.arm_sag);
}

namespace {

// Centre of a finite camera P = [M | p4]: -inv(M) p4; nullopt for an affine one.
std::optional<Vec3> camera_centre(const Mat34& P) {
  const Eigen::Matrix3d M = P.leftCols<3>();
  if (std::abs(M.determinant()) < 1e-12 * std::pow(M.norm(), 3)) return std::nullopt;
  return Vec3(-M.inverse() * P.col(3));
}

// Whether the pipe (radius + margin) crosses the sight line from `c` to `m` (all in {1}).
bool hides(const Vec3& c, const Vec3& m, const Vec3& a, const Vec3& d, double radius_m) {
  // Closest points of the segment c + s (m - c), s in [0, 1], and the line a + t d.
  const Vec3 u = m - c;
  const Vec3 w = c - a;
  const double uu = u.dot(u), ud = u.dot(d), dd = d.dot(d), uw = u.dot(w), dw = d.dot(w);
  const double den = uu * dd - ud * ud;
  double s = den > 1e-12 ? (ud * dw - dd * uw) / den : 0.0;
  s = std::clamp(s, 0.0, 1.0);
  const double t = (dw + s * ud) / dd;
  const double dist = (c + s * u - (a + t * d)).norm();
  return dist < radius_m && s < 1.0 - 1e-6;
}

// The median of a ring 2 to 4 px outside a blob's bounding box (clipped to the image).
int ring_median(const cv::Mat& img, int bx0, int by0, int bx1, int by1) {
  std::array<int, 256> hist{};
  int n = 0;
  for (int y = std::max(0, by0 - 4); y <= std::min(img.rows - 1, by1 + 4); ++y) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    for (int x = std::max(0, bx0 - 4); x <= std::min(img.cols - 1, bx1 + 4); ++x) {
      if (x >= bx0 - 1 && x <= bx1 + 1 && y >= by0 - 1 && y <= by1 + 1) continue;
      ++hist[row[x]];
      ++n;
    }
  }
  int v = 0;
  for (int acc = 0; v < 255; ++v) {
    acc += hist[static_cast<std::size_t>(v)];
    if (2 * acc > n) break;
  }
  return v;
}

bool inside(const ImageSize& im, const Vec2& p, int margin) {
  return p.x() >= margin && p.y() >= margin && p.x() <= im.width - 1 - margin && p.y() <= im.height - 1 - margin;
}

}  // namespace

MarkerCheck predict_marker(const StereoModel& model, const TdhGeometry& geom, const Joints& q,
                           const MarkerOffset& offset, const MarkerFinderConfig& cfg,
                           const std::optional<MarkerPipe>& pipe) {
  MarkerCheck c;
  c.predicted_p0 = model_marker_point(model, geom, q, offset);
  const Vec3 p1 = base_to_torso(q.theta1_rad, c.predicted_p0);
  const auto pred = project_model(model, p1);
  if (!pred) {
    c.status = MarkerStatus::no_prediction;
    c.why = "the model puts the marker behind a camera";
    return c;
  }
  c.left.predicted_px = pred->first;
  c.right.predicted_px = pred->second;
  const ImageSize im = model.image;
  for (auto [side, name] : {std::pair{&c.left, "left"}, std::pair{&c.right, "right"}}) {
    if (!inside(im, side->predicted_px, cfg.edge_margin_px)) {
      side->status = MarkerStatus::outside_image;
      if (c.why.empty()) {
        c.status = MarkerStatus::outside_image;
        c.why = std::string("predicted outside the ") + name + " image";
      }
    } else {
      side->status = MarkerStatus::ok;
    }
  }
  if (!c.why.empty()) return c;
  if (pipe && pipe->diameter_m > 0.0 && pipe->axis_dir.norm() > 0.0) {
    const auto [Pl, Pr] = projection_matrices(model);
    const Vec3 a1 = base_to_torso(q.theta1_rad, pipe->grab_point_m);
    const Vec3 d1 = base_to_torso(q.theta1_rad, pipe->grab_point_m + pipe->axis_dir.normalized()) - a1;
    // The LED's own radius and a little more: a marker grazing the silhouette is not measured.
    const double r = 0.5 * pipe->diameter_m + 0.015;
    for (auto [P, side, name] : {std::tuple{&Pl, &c.left, "left"}, std::tuple{&Pr, &c.right, "right"}}) {
      const auto centre = camera_centre(*P);
      if (centre && hides(*centre, p1, a1, d1, r)) {
        side->status = MarkerStatus::behind_pipe;
        if (c.why.empty()) {
          c.status = MarkerStatus::behind_pipe;
          c.why = std::string("behind the pipe in the ") + name + " image";
        }
      }
    }
    if (!c.why.empty()) return c;
  }
  c.status = MarkerStatus::ok;
  return c;
}

void find_marker(const cv::Mat& img, const MarkerFinderConfig& cfg, MarkerSide& s) {
  const int R = static_cast<int>(std::ceil(cfg.search_radius_px));
  const int cx = static_cast<int>(std::lround(s.predicted_px.x()));
  const int cy = static_cast<int>(std::lround(s.predicted_px.y()));
  const int x0 = std::max(0, cx - R), x1 = std::min(img.cols - 1, cx + R);
  const int y0 = std::max(0, cy - R), y1 = std::min(img.rows - 1, cy + R);
  if (img.empty() || img.type() != CV_8UC1 || x1 <= x0 || y1 <= y0) {
    s.status = MarkerStatus::outside_image;
    return;
  }
  const int w = x1 - x0 + 1, h = y1 - y0 + 1;
  // The surroundings: the window's median (the LED covers a few tens of its pixels).
  std::array<int, 256> hist{};
  int peak = 0;
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    for (int x = x0; x <= x1; ++x) {
      ++hist[row[x]];
      peak = std::max<int>(peak, row[x]);
    }
  }
  int median = 0;
  for (int acc = 0, half = w * h / 2; median < 255; ++median) {
    acc += hist[median];
    if (acc > half) break;
  }
  s.contrast_dn = peak - median;
  if (s.contrast_dn < cfg.min_contrast_dn) {
    s.status = MarkerStatus::not_visible;
    return;
  }
  const int level = median + (s.contrast_dn + 1) / 2;
  // Connected components (8-connected) above the half-contrast level.
  std::vector<std::uint8_t> seen(static_cast<std::size_t>(w) * h, 0);
  std::vector<int> stack;
  int found = 0, found_contrast = 0;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const std::size_t i0 = static_cast<std::size_t>(y - y0) * w + (x - x0);
      if (seen[i0] || img.at<std::uint8_t>(y, x) < level) continue;
      seen[i0] = 1;
      stack.assign(1, static_cast<int>(i0));
      int area = 0, bx0 = x, bx1 = x, by0 = y, by1 = y, cpeak = 0;
      double sw = 0.0, sx = 0.0, sy = 0.0;
      bool touches = false;
      while (!stack.empty()) {
        const int i = stack.back();
        stack.pop_back();
        const int px = x0 + i % w, py = y0 + i / w;
        const int v = img.at<std::uint8_t>(py, px);
        ++area;
        cpeak = std::max(cpeak, v);
        const double wt = v - level + 1;
        sw += wt;
        sx += wt * px;
        sy += wt * py;
        bx0 = std::min(bx0, px), bx1 = std::max(bx1, px), by0 = std::min(by0, py), by1 = std::max(by1, py);
        if (px == x0 || px == x1 || py == y0 || py == y1) touches = true;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = px + dx, ny = py + dy;
            if (nx < x0 || nx > x1 || ny < y0 || ny > y1) continue;
            const std::size_t j = static_cast<std::size_t>(ny - y0) * w + (nx - x0);
            if (seen[j] || img.at<std::uint8_t>(ny, nx) < level) continue;
            seen[j] = 1;
            stack.push_back(static_cast<int>(j));
          }
        }
      }
      const int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
      const double aspect = static_cast<double>(std::max(bw, bh)) / std::min(bw, bh);
      // Compact, wholly inside the window, and bright over the surroundings itself.
      if (touches || area < cfg.min_area_px || area > cfg.max_area_px || aspect > cfg.max_aspect ||
          cpeak - median < cfg.min_contrast_dn)
        continue;
      // ... over its own surroundings too, not only over the window's: a
      // window mostly dark (racked stands) puts the half-contrast level near
      // the sky's grey, and the sky's noise then breaks into small "blobs"
      // that are no brighter than the sky around them.
      if (cpeak - ring_median(img, bx0, by0, bx1, by1) < cfg.min_contrast_dn) continue;
      if (++found == 1) {
        s.found_px = Vec2(sx / sw, sy / sw);
        found_contrast = cpeak - median;
        s.peak_dn = cpeak;
        s.area_px = area;
      }
    }
  }
  if (found == 0) {
    s.status = MarkerStatus::not_visible;
    return;
  }
  if (found > 1) {
    s.status = MarkerStatus::ambiguous;
    return;
  }
  s.contrast_dn = found_contrast;
  s.offset_px = s.found_px - s.predicted_px;
  s.status = MarkerStatus::ok;
}

MarkerCheck check_marker(const cv::Mat& left, const cv::Mat& right, const StereoModel& model,
                         const TdhGeometry& geom, const Joints& q, const MarkerOffset& offset,
                         const MarkerFinderConfig& cfg, const std::optional<MarkerPipe>& pipe) {
  MarkerCheck c = predict_marker(model, geom, q, offset, cfg, pipe);
  if (!c.ok()) return c;
  find_marker(left, cfg, c.left);
  find_marker(right, cfg, c.right);
  for (auto [side, name] : {std::pair{&c.left, "left"}, std::pair{&c.right, "right"}}) {
    if (side->status != MarkerStatus::ok && c.why.empty()) {
      c.status = side->status;
      c.why = std::string(to_string(side->status)) + " in the " + name + " image";
    }
  }
  if (!c.why.empty()) return c;
  const auto ratio = [](double a, double b) { return std::max(a, b) / std::max(1.0, std::min(a, b)); };
  const double peak_ratio = ratio(c.left.peak_dn, c.right.peak_dn);
  const double area_ratio = ratio(c.left.area_px, c.right.area_px);
  if (peak_ratio > cfg.max_pair_peak_ratio || area_ratio > cfg.max_pair_area_ratio) {
    c.status = MarkerStatus::unlike;
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s: peak %d / %d DN, area %d / %d px (left / right)", to_string(c.status),
                  c.left.peak_dn, c.right.peak_dn, c.left.area_px, c.right.area_px);
    c.why = buf;
    return c;
  }
  const Eigen::Matrix3d F = fundamental_matrix(model);
  const Vec2 l = undistort_observed(model, CameraSide::left, c.left.found_px);
  const Vec2 r = undistort_observed(model, CameraSide::right, c.right.found_px);
  const Eigen::Vector3d ln = F * l.homogeneous();
  c.epipolar_px = std::abs(ln.dot(r.homogeneous())) / ln.head<2>().norm();
  c.status = MarkerStatus::ok;
  return c;
}

}  // namespace tdh::vision
