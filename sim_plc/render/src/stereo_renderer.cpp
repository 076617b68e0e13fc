#include "tdh/sim/stereo_renderer.hpp"

#include "tdh/config/yaml_reader.hpp"
#include "tdh/vision/frames.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace tdh::sim {

namespace {

using vision::PinholeCamera;

// Something with an axis and a width, in {1}, ready to draw.
// A mud or rust patch on the target pipe: axial range from the tube's first
// end (m) and lateral range across it (-1 .. 1), with its albedo factor.
struct Patch {
  double ax_lo, ax_hi;
  float lat_lo, lat_hi;
  double factor;
};

// The target pipe's finish while it is drawn (null for everything else).
struct Finish {
  double specular_dn = 0.0;
  const std::vector<Patch>* patches = nullptr;
};

struct Tube {
  Vec3 a1;
  Vec3 b1;
  double half_width_m;
  double albedo;
  bool round;
  Vec3 side1;  // flat bars: the direction across the bar in {1}
  double depth_m = 0.0;
  const Finish* finish = nullptr;
  double depth_bias_m = 0.0;  // drawn as if this much nearer (a tool joint over its pipe)
};

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// row[x] + noise[x], clamped to 0..255. With SSE2, 16 pixels at a time: the
// pixel offset by -128 is a signed byte, and the signed saturating add then
// clamps exactly where the unsigned sum would leave 0..255.
void add_noise(std::uint8_t* row, const std::int8_t* noise, int n) {
  int x = 0;
#if defined(__SSE2__)
  const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
  for (; x + 16 <= n; x += 16) {
    const __m128i p = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x)), bias);
    const __m128i d = _mm_loadu_si128(reinterpret_cast<const __m128i*>(noise + x));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(row + x), _mm_xor_si128(_mm_adds_epi8(p, d), bias));
  }
#endif
  for (; x < n; ++x) {
    const int v = row[x] + noise[x];
    row[x] = static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
  }
}

// Clips the segment a + s (b - a), s in [0, 1], given in camera coordinates, to
// the half-spaces alpha + beta s >= 0 of the near plane and the widened view
// frustum. Returns false when nothing is left.
bool clip_to_view(const PinholeCamera& cam, const vision::ImageSize& img, const Vec3& a, const Vec3& b,
                  double margin_norm, double& s0, double& s1) {
  const Vec3 d = b - a;
  const double xl = (-0.5 - cam.cx) / cam.fx - margin_norm;
  const double xr = (img.width - 0.5 - cam.cx) / cam.fx + margin_norm;
  const double yt = (-0.5 - cam.cy) / cam.fy - margin_norm;
  const double yb = (img.height - 0.5 - cam.cy) / cam.fy + margin_norm;
  // Each row: alpha, beta of one constraint.
  const double cons[5][2] = {
      {a.z() - 0.05, d.z()},
      {a.x() - xl * a.z(), d.x() - xl * d.z()},
      {xr * a.z() - a.x(), xr * d.z() - d.x()},
      {a.y() - yt * a.z(), d.y() - yt * d.z()},
      {yb * a.z() - a.y(), yb * d.z() - d.y()},
  };
  s0 = 0.0;
  s1 = 1.0;
  for (const auto& c : cons) {
    const double alpha = c[0];
    const double beta = c[1];
    if (std::abs(beta) < 1e-15) {
      if (alpha < 0.0) return false;
      continue;
    }
    const double s = -alpha / beta;
    if (beta > 0.0) {
      s0 = std::max(s0, s);
    } else {
      s1 = std::min(s1, s);
    }
  }
  return s1 > s0;
}

// Lambert shading across a cylinder (ambient plus diffuse), from the lateral
// position lat = e / hw across it, in float (a grey level needs no more).
constexpr double kAmbient = 0.55;
constexpr double kDiffuse = 0.55;
inline double round_shade(float lat_raw, float ns, float nv, double albedo_dn) {
  const float lat = std::clamp(lat_raw, -1.0f, 1.0f);
  const float lit = lat * ns + std::sqrt(1.0f - lat * lat) * nv;
  return albedo_dn * (kAmbient + kDiffuse * std::max(0.0f, lit));
}

// A grey level, rounded and clamped to a byte.
inline std::uint8_t to_dn(double v) { return static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0)); }

// One row across a round tube: lat = e lat_scale, e = (x - cx) nx + e0.
struct RoundRow {
  double cx;
  double nx;
  double e0;
  float lat_scale;
  float ns;
  float nv;
  double albedo_dn;
};

#if defined(__SSE2__)
// Four doubles (two pairs) to four bytes: v + 1/2 clamped to 0..255, truncated.
inline void store_dn4(std::uint8_t* out, __m128d v01, __m128d v23) {
  const __m128d half = _mm_set1_pd(0.5), lo = _mm_setzero_pd(), hi = _mm_set1_pd(255.0);
  v01 = _mm_min_pd(_mm_max_pd(_mm_add_pd(v01, half), lo), hi);
  v23 = _mm_min_pd(_mm_max_pd(_mm_add_pd(v23, half), lo), hi);
  const __m128i i = _mm_unpacklo_epi64(_mm_cvttpd_epi32(v01), _mm_cvttpd_epi32(v23));
  const __m128i b = _mm_packus_epi16(_mm_packs_epi32(i, i), _mm_setzero_si128());
  const int four = _mm_cvtsi128_si32(b);
  std::memcpy(out, &four, sizeof four);
}
#endif

// The fully covered columns xa..xb of a round tube's row: shaded, vignetted.
// With SSE2 four columns at a time, by the same operations in the same
// precisions as round_shade and to_dn, hence the same grey levels.
void fill_round(std::uint8_t* row, const float* gain, int xa, int xb, const RoundRow& r) {
  int x = xa;
#if defined(__SSE2__)
  const __m128d cx = _mm_set1_pd(r.cx), nx = _mm_set1_pd(r.nx), e0 = _mm_set1_pd(r.e0);
  const __m128 scale = _mm_set1_ps(r.lat_scale), ns = _mm_set1_ps(r.ns), nv = _mm_set1_ps(r.nv);
  const __m128 one = _mm_set1_ps(1.0f), minus_one = _mm_set1_ps(-1.0f), zero = _mm_setzero_ps();
  const __m128d ambient = _mm_set1_pd(kAmbient), diffuse = _mm_set1_pd(kDiffuse);
  const __m128d albedo = _mm_set1_pd(r.albedo_dn);
  for (; x + 3 <= xb; x += 4) {
    const __m128d x01 = _mm_cvtepi32_pd(_mm_set_epi32(0, 0, x + 1, x));
    const __m128d x23 = _mm_cvtepi32_pd(_mm_set_epi32(0, 0, x + 3, x + 2));
    const __m128d e01 = _mm_add_pd(_mm_mul_pd(_mm_sub_pd(x01, cx), nx), e0);
    const __m128d e23 = _mm_add_pd(_mm_mul_pd(_mm_sub_pd(x23, cx), nx), e0);
    const __m128 e = _mm_movelh_ps(_mm_cvtpd_ps(e01), _mm_cvtpd_ps(e23));
    const __m128 lat = _mm_min_ps(_mm_max_ps(_mm_mul_ps(e, scale), minus_one), one);
    const __m128 root = _mm_sqrt_ps(_mm_sub_ps(one, _mm_mul_ps(lat, lat)));
    const __m128 lit = _mm_max_ps(_mm_add_ps(_mm_mul_ps(lat, ns), _mm_mul_ps(root, nv)), zero);
    const __m128d l01 = _mm_cvtps_pd(lit), l23 = _mm_cvtps_pd(_mm_movehl_ps(lit, lit));
    const __m128 g = _mm_loadu_ps(gain + x);
    const __m128d g01 = _mm_cvtps_pd(g), g23 = _mm_cvtps_pd(_mm_movehl_ps(g, g));
    const __m128d s01 = _mm_mul_pd(albedo, _mm_add_pd(ambient, _mm_mul_pd(diffuse, l01)));
    const __m128d s23 = _mm_mul_pd(albedo, _mm_add_pd(ambient, _mm_mul_pd(diffuse, l23)));
    store_dn4(row + x, _mm_mul_pd(s01, g01), _mm_mul_pd(s23, g23));
  }
#endif
  for (; x <= xb; ++x) {
    const double e = (x - r.cx) * r.nx + r.e0;
    row[x] = to_dn(round_shade(static_cast<float>(e) * r.lat_scale, r.ns, r.nv, r.albedo_dn) * gain[x]);
  }
}

// The fully covered columns xa..xb of a flat bar's row: one grey, vignetted.
void fill_flat(std::uint8_t* row, const float* gain, int xa, int xb, double shade) {
  int x = xa;
#if defined(__SSE2__)
  const __m128d s = _mm_set1_pd(shade);
  for (; x + 3 <= xb; x += 4) {
    const __m128 g = _mm_loadu_ps(gain + x);
    store_dn4(row + x, _mm_mul_pd(s, _mm_cvtps_pd(g)), _mm_mul_pd(s, _mm_cvtps_pd(_mm_movehl_ps(g, g))));
  }
#endif
  for (; x <= xb; ++x) row[x] = to_dn(shade * gain[x]);
}

// A constraint a0 + ay dy + b dx >= 0 on the columns of one row (dx = x - cx,
// dy the row's offset): for b != 0 a lower or upper bound on x linear in dy,
// for a flat one (|b| < flat) a test of the whole row (|b dx| < 1e-10 then,
// far inside the margins the bounds carry).
class RowBound {
 public:
  RowBound(double a0, double ay, double b, double cx, double flat = 1e-13) {
    if (std::abs(b) < flat) {
      kind_ = 0;
      p_ = a0;
      q_ = ay;
    } else {
      kind_ = b > 0.0 ? 1 : -1;
      p_ = cx - a0 / b;
      q_ = -ay / b;
    }
  }
  // Narrows [lo, hi] for the row at dy (empty: lo > hi).
  void apply(double dy, double& lo, double& hi) const {
    const double v = p_ + q_ * dy;
    if (kind_ > 0) {
      lo = std::max(lo, v);
    } else if (kind_ < 0) {
      hi = std::min(hi, v);
    } else if (v < 0.0) {
      hi = lo - 1.0;
    }
  }

 private:
  int kind_;
  double p_;
  double q_;
};

// floor and ceil of a column bound already clipped to the image and its
// margin (-2 < v < 642): the sum with 1024 is positive, so truncation floors
// (std::floor is a long instruction sequence without SSE4.1, and a row takes
// six). The sum may round a bound within 2e-13 of a whole column onto it:
// the bounds carry margins far wider than that.
inline int floor_px(double v) { return static_cast<int>(v + 1024.0) - 1024; }
inline int ceil_px(double v) { return -floor_px(-v); }

struct Sample {
  Vec2 c;          // projected axis point, observed pixels
  double hw;       // half-width, px
  Vec2 side_img;   // image direction of the +side
  double ns, nv;   // light . side, light . towards-camera
};

class Painter {
 public:
  Painter(const PinholeCamera& cam, const vision::ImageSize& size, const StereoRenderer::CameraCache& cache,
          cv::Mat& img, const Vec3& light1)
      : cam_(cam), size_(size), cache_(cache), img_(img), light1_(light1), centre1_(cam.centre_torso()) {}

  void tube(const Tube& t) {
    const Vec3 a = cam_.to_camera(t.a1);
    const Vec3 b = cam_.to_camera(t.b1);
    double s0 = 0.0, s1 = 1.0;
    if (!clip_to_view(cam_, size_, a, b, 0.12, s0, s1)) return;
    const Vec3 p0 = t.a1 + s0 * (t.b1 - t.a1);
    const Vec3 p1 = t.a1 + s1 * (t.b1 - t.a1);
    const double length = (t.b1 - t.a1).norm();
    ax0_ = s0 * length;
    ax_len_ = (s1 - s0) * length;
    const auto u0 = vision::project_undistorted(cam_, p0);
    const auto u1 = vision::project_undistorted(cam_, p1);
    if (!u0 || !u1) return;
    // A sample every 4 px: the chord of a distorted silhouette between samples
    // departs from the true curve by far less than 0.01 px.
    const int n = std::clamp(static_cast<int>(std::ceil((*u1 - *u0).norm() / 4.0)), 1, 400);
    const Vec3 axis = (t.b1 - t.a1).normalized();
    samples_.clear();
    for (int i = 0; i <= n; ++i) {
      const Vec3 p = p0 + (static_cast<double>(i) / n) * (p1 - p0);
      const Vec3 to_cam = (centre1_ - p).normalized();
      Vec3 side = t.round ? axis.cross(to_cam) : t.side1;
      if (side.norm() < 1e-9) return;
      side.normalize();
      const auto c = vision::project(cam_, p);
      const auto sp = vision::project(cam_, p + t.half_width_m * side);
      const auto sm = vision::project(cam_, p - t.half_width_m * side);
      if (!c || !sp || !sm) return;
      Sample s;
      s.c = *c;
      s.hw = 0.5 * (*sp - *sm).norm();
      s.side_img = *sp - *sm;
      s.ns = side.dot(light1_);
      s.nv = to_cam.dot(light1_);
      samples_.push_back(s);
    }
    n_ = n;
    for (int i = 0; i < n; ++i) {
      seg_ = i;
      segment(samples_[i], samples_[i + 1], t, i == n - 1);
    }
  }

  void led(const Vec3& p1, double radius_m, double peak_dn, double bloom_dn) {
    const auto c = vision::project(cam_, p1);
    if (!c) return;
    const double z = cam_.to_camera(p1).z();
    const double r = cam_.fx * radius_m / z;
    const double sigma = std::max(1.2, r);
    const double reach = r + 4.0 * sigma;
    const int x0 = std::max(0, static_cast<int>(std::floor(c->x() - reach)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::ceil(c->x() + reach)));
    const int y0 = std::max(0, static_cast<int>(std::floor(c->y() - reach)));
    const int y1 = std::min(size_.height - 1, static_cast<int>(std::ceil(c->y() + reach)));
    const double inv2s2 = 1.0 / (2.0 * sigma * sigma);
    for (int y = y0; y <= y1; ++y) {
      std::uint8_t* row = img_.ptr<std::uint8_t>(y);
      const float* gain = cache_.gain.data() + static_cast<std::size_t>(y) * size_.width;
      for (int x = x0; x <= x1; ++x) {
        const double dx = x - c->x();
        const double dy = y - c->y();
        const double d2 = dx * dx + dy * dy;
        const double d = std::sqrt(d2);
        const double core = std::clamp(r - d + 0.5, 0.0, 1.0);
        const double v = (peak_dn * core + bloom_dn * std::exp(-d2 * inv2s2)) * gain[x];
        row[x] = static_cast<std::uint8_t>(std::min(255.0, row[x] + v + 0.5));
      }
    }
  }

 private:
  void segment(const Sample& s0, const Sample& s1, const Tube& t, bool last) {
    const Vec2 dir = s1.c - s0.c;
    const double len2 = dir.squaredNorm();
    if (len2 < 1e-12) return;
    const double inv_len = 1.0 / std::sqrt(len2);
    const Vec2 nrm(-dir.y() * inv_len, dir.x() * inv_len);
    const double side_sign = s0.side_img.dot(nrm) >= 0.0 ? 1.0 : -1.0;
    const double reach = std::max(s0.hw, s1.hw) + 1.5;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min(s0.c.x(), s1.c.x()) - reach)));
    const int x1 = std::min(size_.width - 1, static_cast<int>(std::ceil(std::max(s0.c.x(), s1.c.x()) + reach)));
    // Every pixel drawn lies in the rectangle 0 <= tt <= 1, |e| <= hw_max
    // about the segment: its rows span the ends' rows widened by hw_max |nrm.y|
    // only (a steep segment's bounding box, widened by the full reach, has
    // several times the rows, each costing the column clipping below). The
    // margin only guards the rounding of the extent.
    const double hw_max = std::max(s0.hw, s1.hw) + 0.5;
    const double y_reach = hw_max * std::abs(nrm.y()) + 1e-6;
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min(s0.c.y(), s1.c.y()) - y_reach)));
    const int y1 = std::min(size_.height - 1, static_cast<int>(std::ceil(std::max(s0.c.y(), s1.c.y()) + y_reach)));
    if (x0 > x1 || y0 > y1) return;
    const double flat_shade = t.albedo * 255.0 * (kAmbient + kDiffuse * std::max(0.0, s0.nv));
    const double t_max = last ? 1.0 + 1e-9 : 1.0;
    const double inv_len2 = 1.0 / len2;
    const double dtt = dir.x() * inv_len2;
    const double dhw = s1.hw - s0.hw;
    const float ns = static_cast<float>(s0.ns), nv = static_cast<float>(s0.nv);
    const double albedo_dn = t.albedo * 255.0;
    // Along a row tt, e and the half-width are linear in x, and so is every
    // bound below in the row (dx = x - c0.x, dy = y - c0.y):
    //   tt = dx tx + dy ty,  e = dx nx + dy ny,  hw = hw0 + tt dhw.
    // Each constraint a0 + ay dy + b dx >= 0 is turned once per segment into
    // a bound on x linear in dy, so a row costs a few multiply-adds.
    const double tx = dir.x() * inv_len2, ty = dir.y() * inv_len2;
    const double nx = nrm.x(), ny = nrm.y();
    const double c0x = s0.c.x();
    const double bm = tx * dhw - nx, bp = tx * dhw + nx;  // slopes of hw -/+ e
    const double hy = ty * dhw;                           // hw's change with dy
    // The columns where 0 <= tt <= 1 and |e| <= the larger half-width,
    // widened by one (flat below 1e-12 as ever): they set the row's shading
    // scale, so the grey levels are those of the per-pixel fill this replaced.
    const RowBound reach_b[4] = {
        RowBound(0.0, ty, tx, c0x, 1e-12), RowBound(1.0, -ty, -tx, c0x, 1e-12),
        RowBound(hw_max, ny, nx, c0x, 1e-12), RowBound(hw_max, -ny, -nx, c0x, 1e-12)};
    // The columns that may be drawn at all: 0 <= tt < t_max, hw - |e| > -1/2
    // (a margin outwards) ...
    const RowBound outer_b[4] = {
        RowBound(1e-9, ty, tx, c0x), RowBound(t_max + 1e-9, -ty, -tx, c0x),
        RowBound(s0.hw + 0.5 + 1e-6, hy - ny, bm, c0x), RowBound(s0.hw + 0.5 + 1e-6, hy + ny, bp, c0x)};
    // ... and those certainly covered fully, hw - |e| >= 1/2 (a margin inwards).
    const RowBound inner_b[4] = {
        RowBound(-1e-9, ty, tx, c0x), RowBound(1.0 - 1e-9, -ty, -tx, c0x),
        RowBound(s0.hw - 0.5 - 1e-6, hy - ny, bm, c0x), RowBound(s0.hw - 0.5 - 1e-6, hy + ny, bp, c0x)};
    for (int y = y0; y <= y1; ++y) {
      const double dy = y - s0.c.y();
      double lo = x0 - 1.0, hi = x1 + 1.0;
      for (const RowBound& b : reach_b) b.apply(dy, lo, hi);
      if (!(lo <= hi)) continue;
      const int xa = std::max(x0, floor_px(lo) - 1);
      const int xb = std::min(x1, ceil_px(hi) + 1);
      if (xa > xb) continue;
      double glo = xa - 0.5, ghi = xb + 0.5;
      for (const RowBound& b : outer_b) b.apply(dy, glo, ghi);
      if (!(glo <= ghi)) continue;
      const int ga = std::max(xa, floor_px(glo));
      const int gb = std::min(xb, ceil_px(ghi));
      double ilo = ga, ihi = gb;
      for (const RowBound& b : inner_b) b.apply(dy, ilo, ihi);
      int ia = gb + 1, ib = gb;
      if (ilo <= ihi) {
        ia = std::max(ga, ceil_px(ilo));
        ib = std::min(gb, floor_px(ihi));
        if (ia > ib) ia = gb + 1, ib = gb;
      }
      // The half-width changes by well under a thousandth of itself across
      // one row of a segment: one reciprocal per row serves the shading.
      const double tt_a = ((xa - c0x) * dir.x() + dy * dir.y()) * inv_len2;
      const double tt_mid = std::clamp(tt_a + 0.5 * (xb - xa) * dtt, 0.0, 1.0);
      const float lat_scale = static_cast<float>(side_sign / (s0.hw + tt_mid * dhw));
      std::uint8_t* row = img_.ptr<std::uint8_t>(y);
      const float* gain = cache_.gain.data() + static_cast<std::size_t>(y) * size_.width;
      const double tt_y = dy * ty, e_y = dy * ny;
      auto edge_pixel = [&](int x) {
        const double dx = x - c0x;
        const double tt = dx * tx + tt_y;
        if (tt < 0.0 || tt >= t_max) return;
        const double hw = s0.hw + tt * dhw;
        const double e = dx * nx + e_y;
        const double cov = std::clamp(hw - std::abs(e) + 0.5, 0.0, 1.0);
        if (cov <= 0.0) return;
        const double shade = t.round ? round_shade(static_cast<float>(e) * lat_scale, ns, nv, albedo_dn) : flat_shade;
        row[x] = to_dn(cov >= 1.0 ? shade * gain[x] : row[x] * (1.0 - cov) + shade * gain[x] * cov);
      };
      if (t.finish) {
        // The target pipe's finish: every column by itself (patches, highlight).
        const Finish& f = *t.finish;
        const float lat_s = static_cast<float>(ns / std::sqrt(ns * ns + (nv + 1.0f) * (nv + 1.0f)));
        for (int x = ga; x <= gb; ++x) {
          const double dx = x - c0x;
          const double tt = dx * tx + tt_y;
          if (tt < 0.0 || tt >= t_max) continue;
          const double hw = s0.hw + tt * dhw;
          const double e = dx * nx + e_y;
          const double cov = std::clamp(hw - std::abs(e) + 0.5, 0.0, 1.0);
          if (cov <= 0.0) continue;
          const float lat = std::clamp(static_cast<float>(e) * lat_scale, -1.0f, 1.0f);
          const double ax = ax0_ + (seg_ + std::clamp(tt, 0.0, 1.0)) / n_ * ax_len_;
          double albedo = albedo_dn;
          if (f.patches) {
            for (const Patch& p : *f.patches) {
              if (ax >= p.ax_lo && ax <= p.ax_hi && lat >= p.lat_lo && lat <= p.lat_hi) albedo = std::min(255.0, albedo * p.factor);
            }
          }
          double shade = round_shade(lat, ns, nv, albedo);
          if (f.specular_dn > 0.0) {
            const float d = (lat - lat_s) / 0.12f;
            shade += f.specular_dn * std::exp(-d * d);
          }
          row[x] = to_dn(cov >= 1.0 ? shade * gain[x] : row[x] * (1.0 - cov) + shade * gain[x] * cov);
        }
        continue;
      }
      // One loop with one call of edge_pixel, which the compiler then inlines.
      for (int x = ga; x <= gb; ++x) {
        if (x == ia) {
          if (t.round) {
            fill_round(row, gain, ia, ib, {c0x, nx, e_y, lat_scale, ns, nv, albedo_dn});
          } else {
            fill_flat(row, gain, ia, ib, flat_shade);
          }
          x = ib;
          continue;
        }
        edge_pixel(x);
      }
    }
  }

  const PinholeCamera& cam_;
  const vision::ImageSize& size_;
  const StereoRenderer::CameraCache& cache_;
  cv::Mat& img_;
  Vec3 light1_;
  Vec3 centre1_;
  std::vector<Sample> samples_;
  double ax0_ = 0.0, ax_len_ = 0.0;  // the drawn part of the tube, along its axis from a1
  int seg_ = 0, n_ = 1;
};

StereoRenderer::CameraCache make_cache(const vision::ImageSize& size, const PinholeCamera& cam,
                                       const RenderOptions& o) {
  StereoRenderer::CameraCache c;
  c.background.create(size.height, size.width, CV_8UC1);
  c.gain.resize(static_cast<std::size_t>(size.width) * size.height);
  const double rc2 = cam.cx * cam.cx + cam.cy * cam.cy;
  for (int y = 0; y < size.height; ++y) {
    std::uint8_t* row = c.background.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const double dx = x - cam.cx;
      const double dy = y - cam.cy;
      const double g = 1.0 - o.vignetting * (dx * dx + dy * dy) / rc2;
      c.gain[static_cast<std::size_t>(y) * size.width + x] = static_cast<float>(g);
      // A backdrop brighter at the top (sky, derrick) with a faint low-frequency texture.
      const double level = o.background_dn * (0.9 + 0.15 * (1.0 - static_cast<double>(y) / size.height)) +
                           4.0 * std::sin(x / 37.0) * std::sin(y / 23.0);
      row[x] = static_cast<std::uint8_t>(std::clamp(level * g + 0.5, 0.0, 255.0));
    }
  }
    if (o.deck.enabled) {
    // The ray through each pixel met with the deck plane y1 = -height (z0 = -y1).
    const std::size_t n = static_cast<std::size_t>(size.width) * size.height;
    c.deck_x1.assign(n, 0.0f);
    c.deck_z1.assign(n, 0.0f);
    c.deck_footprint.assign(n, 1.0f);
    const Vec3 centre = cam.centre_torso();
    const vision::Mat3 Rt = cam.R.transpose();
    for (int y = 0; y < size.height; ++y) {
      for (int x = 0; x < size.width; ++x) {
        const Vec2 u = vision::undistort_pixel(cam, Vec2(x, y));
        const Vec3 d = Rt * Vec3((u.x() - cam.cx) / cam.fx, (u.y() - cam.cy) / cam.fy, 1.0);
        const std::size_t i = static_cast<std::size_t>(y) * size.width + x;
        // Rays that miss the deck (above the horizon) see it far away.
        const double s = d.y() > 1e-3 ? (-o.deck.height_m - centre.y()) / d.y() : 1e3;
        const Vec3 p = centre + std::min(s, 1e3) * d;
        c.deck_x1[i] = static_cast<float>(p.x());
        c.deck_z1[i] = static_cast<float>(p.z());
        // Metres of deck per pixel across the ray (foreshortening aside).
        c.deck_footprint[i] = static_cast<float>(std::min(s, 1e3) * d.norm() / cam.fx);
      }
    }
  }
  if (o.light.gradient != 0.0 || o.light.night) {
    c.light.assign(static_cast<std::size_t>(size.width) * size.height, 1.0f);
    const double hx = o.light.hot_spot.x() * size.width, hy = o.light.hot_spot.y() * size.height;
    const double r = o.light.hot_spot_radius * size.width;
    for (int y = 0; y < size.height; ++y) {
      for (int x = 0; x < size.width; ++x) {
        double l = 1.0 + o.light.gradient * (2.0 * x / (size.width - 1) - 1.0);
        if (o.light.night) {
          const double d2 = ((x - hx) * (x - hx) + (y - hy) * (y - hy)) / (r * r);
          l *= o.light.night_base + (o.light.hot_spot_gain - o.light.night_base) * std::exp(-d2);
        }
        c.light[static_cast<std::size_t>(y) * size.width + x] = static_cast<float>(std::max(0.0, l));
      }
    }
  }
  return c;
}
}  // namespace

std::vector<Bar> default_rig_clutter() {
  std::vector<Bar> bars;
  // The monkey board: a flat beam across the back of the view.
  bars.push_back({{-1.8, 2.75, 0.22}, {1.8, 2.75, 0.22}, 0.07, 0.22, false});
  // Its fingers, pointing towards the well between the racked pipes.
  for (double x = -1.5; x <= 1.51; x += 0.3) bars.push_back({{x, 2.75, 0.18}, {x, 2.45, 0.18}, 0.02, 0.35, true});
  return bars;
}

std::vector<ClutterPipe> default_racked_pipes() {
  std::vector<ClutterPipe> out;
  auto add = [&](double x, double y, double diameter, double albedo) {
    ClutterPipe c;
    c.segment.bottom_m = Vec3(x, y - 0.08, -3.0);
    c.segment.axis_dir = Vec3(0.0, 0.035, 1.0).normalized();  // leaning back into the fingers
    c.segment.length_m = 9.0;
    c.segment.diameter_m = diameter;
    c.segment.albedo = albedo;
    out.push_back(c);
  };
  // The fingerboard racks on both sides of the well: drill pipe as dark as
  // the target (further away, hence narrower in the image), lighter tubing.
  for (double x : {-2.4, -2.1, -1.8, 1.8, 2.1, 2.4}) {
    add(x, 3.0, 0.073, 0.12);
    add(x + 0.15, 3.25, 0.089, 0.35);
  }
  // Dark drill collars at the inner ends of the racks: wider than the pipe.
  add(-1.65, 3.45, 0.159, 0.12);
  add(1.65, 3.5, 0.159, 0.10);
  return out;
}

StereoRenderer::StereoRenderer(const World& world, RenderOptions options, unsigned seed)
    : world_(world), options_(options), seed_(seed), rig_clutter_(default_rig_clutter()) {
  left_cache_ = make_cache(world_.rig.image, world_.rig.left, options_);
  right_cache_ = make_cache(world_.rig.image, world_.rig.right, options_);
  // Sensor noise comes from one table drawn once; each frame reads it at an
  // offset derived from (seed, frame id, camera): as random as needed for
  // detection tests, and far cheaper than drawing 600k normals per pair.
  const std::size_t n = static_cast<std::size_t>(world_.rig.image.width) * world_.rig.image.height + 65536;
  noise_table_.resize(n);
  std::mt19937 rng(seed_);
  std::normal_distribution<double> nd(0.0, options_.noise_sigma_dn);
  for (auto& v : noise_table_) v = static_cast<std::int8_t>(std::clamp(std::lround(nd(rng)), -127L, 127L));
  // The deck's stains and painted lines, drawn after the noise table so that
  // it stays what it always was for a seed.
  std::uniform_real_distribution<double> ux(-1.6, 1.6), uy(0.8, 4.0), ur(0.08, 0.35), uw(0.05, 0.10);
  for (int i = 0; i < options_.deck.stains; ++i) {
    const double x = ux(rng), y = uy(rng);
    stains_.emplace_back(x, y, ur(rng));
  }
  for (int i = 0; i < options_.deck.painted_lines; ++i) {
    const double along = (i % 2 == 0) ? 0.0 : 1.0;
    const double offset = along == 0.0 ? ux(rng) : uy(rng);
    paint_lines_.emplace_back(along, offset, uw(rng));
  }
}

bool RenderOptions::field_effects() const {
  return deck.enabled || finish.level_to_deck > 0.0 || finish.specular_dn > 0.0 || finish.tool_joint_length_m > 0.0 ||
         finish.patches > 0 || light.gradient != 0.0 || light.shadow_factor < 1.0 || light.sun_shadow_factor < 1.0 || light.night ||
         light.exposure_amplitude > 0.0 || rain.streaks > 0;
}

namespace {
// A smooth 0..1 coverage of a stripe |d| < half_width seen with footprint fp.
inline double stripe(double d, double half_width, double fp) {
  return std::clamp((half_width - std::abs(d)) / fp + 0.5, 0.0, 1.0);
}
inline double frac(double v) { return v - std::floor(v); }
}  // namespace

namespace {

// A caster's cast shadow on the deck plane z0 = h as linear forms in the deck
// point P = (x0, y0, h): the signed distance across it between the sun's ray
// from P and the caster's axis (|across| < r: in the shadow), the place
// along the axis nearest that ray (0 .. len), and the distance up the ray to
// it (> 0: the caster is between P and the sun; it widens the penumbra).
struct ShadowForm {
  double across[3], along[3], up[3];  // f(P) = f[0] x0 + f[1] y0 + f[2]
  double len, r;
};

}  // namespace

void StereoRenderer::paint_deck(const CameraCache& cache, double theta1_rad, const std::vector<Caster>& casters,
                                cv::Mat& img) const {
  const DeckOptions& d = options_.deck;
  const vision::ImageSize& size = world_.rig.image;
  const double c = std::cos(theta1_rad), s = std::sin(theta1_rad);
  const LightOptions& lo = options_.light;
  std::vector<ShadowForm> forms;
  if (lo.sun_shadow_factor < 1.0) {
    const double el = lo.sun_elevation_deg * M_PI / 180.0, az = lo.sun_azimuth_deg * M_PI / 180.0;
    const Vec3 sun(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));  // towards the sun
    for (const Caster& k : casters) {
      // The sun's ray P + t sun and the axis a + u dir, nearest each other at
      // u = (b e - c dd) / den, t = (a e - b dd) / den with w = a - P, b = dir.sun,
      // dd = dir.w, e = sun.w (unit vectors: a = c = 1): linear in P.
      const double b = k.d.dot(sun), den = 1.0 - b * b;
      if (den < 1e-9) continue;  // along the sun's rays: a point of shadow
      const Vec3 n = sun.cross(k.d).normalized();
      ShadowForm f;
      f.len = k.len;
      f.r = k.r;
      // across = n . (P - a); u = (b (sun . (a - P)) - dir . (a - P)) / den; t = (sun . (a - P) - b dir . (a - P)) / den.
      const Vec3 u_grad = (k.d - b * sun) / den;   // du/dP
      const Vec3 t_grad = (b * k.d - sun) / den;   // dt/dP
      const Vec3 at_deck(0.0, 0.0, d.height_m);
      f.across[0] = n.x();
      f.across[1] = n.y();
      f.across[2] = n.dot(at_deck - k.a);
      f.along[0] = u_grad.x();
      f.along[1] = u_grad.y();
      f.along[2] = u_grad.dot(at_deck - k.a);
      f.up[0] = t_grad.x();
      f.up[1] = t_grad.y();
      f.up[2] = t_grad.dot(at_deck - k.a);
      forms.push_back(f);
    }
  }
  const double penumbra_per_m = lo.sun_diameter_deg * M_PI / 180.0;
  for (int y = 0; y < size.height; ++y) {
    std::uint8_t* row = img.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * size.width + x;
      // {1} -> {0} on the deck (eq. 4-2): x0 = c x1 - s z1, y0 = s x1 + c z1.
      const double x1 = cache.deck_x1[i], z1 = cache.deck_z1[i];
      const double x0 = c * x1 - s * z1, y0 = s * x1 + c * z1;
      const double fp = std::max(1e-4, static_cast<double>(cache.deck_footprint[i]));
      double level = 1.0;
      if (d.texture == DeckTexture::planks) {
        const double k = std::floor(x0 / d.plank_width_m);
        const double u = static_cast<double>(splitmix64(static_cast<std::uint64_t>(static_cast<std::int64_t>(k) + 100000)) >> 11) /
                         9007199254740992.0;
        level = 1.0 + d.plank_spread * (2.0 * u - 1.0) + 0.03 * std::sin(y0 * 23.0 + 7.0 * u);
        const double to_seam = std::min(frac(x0 / d.plank_width_m), 1.0 - frac(x0 / d.plank_width_m)) * d.plank_width_m;
        level *= 1.0 - (1.0 - d.seam_level) * stripe(to_seam, 0.5 * d.seam_width_m, fp);
      } else if (d.texture == DeckTexture::grating) {
        const double to_gap = (frac(y0 / d.grating_pitch_m) - 0.5) * d.grating_pitch_m;
        level = 1.0 - (1.0 - d.gap_level) * stripe(to_gap, 0.5 * d.grating_gap_m, fp);
        const double to_rod = (frac(x0 / 0.10) - 0.5) * 0.10;
        level = std::max(level, stripe(to_rod, 0.003, fp));
      }
      for (const Vec3& st : stains_) {
        const double dx = (x0 - st.x()) / st.z(), dy = (y0 - st.y()) / (0.6 * st.z());
        const double r2 = dx * dx + dy * dy;
        if (r2 < 1.0) level *= 1.0 - (1.0 - d.stain_level) * std::min(1.0, 4.0 * (1.0 - r2));
      }
      for (const Vec3& pl : paint_lines_) {
        const double v = pl.x() == 0.0 ? x0 : y0;
        const double cov = stripe(v - pl.y(), 0.5 * pl.z(), fp);
        if (cov > 0.0) level = level * (1.0 - cov) + d.paint_level * cov;
      }
      if (!forms.empty()) {
        double shade = 0.0;  // the darkest cast shadow here, 0 .. 1 (overlapping ones do not add)
        for (const ShadowForm& f : forms) {
          const double across = f.across[0] * x0 + f.across[1] * y0 + f.across[2];
          if (std::abs(across) > 4.0 * f.r + 0.05) continue;  // far outside (wider than any penumbra here)
          const double up = f.up[0] * x0 + f.up[1] * y0 + f.up[2];
          if (up <= 0.0) continue;
          const double along = f.along[0] * x0 + f.along[1] * y0 + f.along[2];
          const double blur = std::max(fp, penumbra_per_m * up);
          const double cov = stripe(across, f.r, blur) * stripe(along - 0.5 * f.len, 0.5 * f.len, blur);
          shade = std::max(shade, cov);
        }
        level *= 1.0 - (1.0 - lo.sun_shadow_factor) * shade;
      }
      row[x] = to_dn(d.level_dn * level * cache.gain[i]);
    }
  }
}

void StereoRenderer::apply_light(const CameraCache& cache, double theta1_rad, std::uint64_t frame_id, int camera,
                                 cv::Mat& img) const {
  const LightOptions& l = options_.light;
  const vision::ImageSize& size = world_.rig.image;
  double exposure = 1.0;
  if (l.exposure_amplitude > 0.0) {
    // Each camera's auto-exposure swings on its own (a quarter period apart).
    const double t = static_cast<double>(frame_id) / l.frame_rate_hz + 0.25 * camera * l.exposure_period_s;
    exposure = 1.0 + l.exposure_amplitude * std::sin(2.0 * M_PI * t / l.exposure_period_s);
  }
  const bool shadow = l.shadow_factor < 1.0 && !cache.deck_x1.empty();
  if (cache.light.empty() && !shadow && exposure == 1.0) return;
  const double c = std::cos(theta1_rad), s = std::sin(theta1_rad);
  const double a = l.shadow_angle_deg * M_PI / 180.0;
  const double nx = -std::sin(a), ny = std::cos(a);  // across the band, in {0}
  for (int y = 0; y < size.height; ++y) {
    std::uint8_t* row = img.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * size.width + x;
      double g = exposure * (cache.light.empty() ? 1.0 : cache.light[i]);
      if (shadow) {
        // The shadow falls on the deck and on whatever stands before it at
        // this pixel: a hard band across the pipe and the deck.
        const double x1 = cache.deck_x1[i], z1 = cache.deck_z1[i];
        const double x0 = c * x1 - s * z1, y0 = s * x1 + c * z1;
        const double across = nx * x0 + ny * (y0 - l.shadow_offset_m);
        const double fp = std::max(1e-4, static_cast<double>(cache.deck_footprint[i]));
        g *= 1.0 - (1.0 - l.shadow_factor) * stripe(across, 0.5 * l.shadow_width_m, fp);
      }
      row[x] = to_dn(row[x] * g);
    }
  }
}

void StereoRenderer::add_rain(std::uint64_t key, cv::Mat& img) const {
  std::mt19937_64 rng(key);
  std::uniform_real_distribution<double> ux(0.0, img.cols - 1.0), uy(-40.0, img.rows - 1.0), ul(15.0, 60.0), ua(0.4, 1.0);
  for (int k = 0; k < options_.rain.streaks; ++k) {
    const double x0 = ux(rng), y0 = uy(rng), len = ul(rng), amp = ua(rng) * options_.rain.level_dn;
    // Falling drops, slanted by the wind, one pixel wide, brighter in the middle.
    for (int j = 0; j < static_cast<int>(len); ++j) {
      const int y = static_cast<int>(y0) + j;
      if (y < 0 || y >= img.rows) continue;
      const double xf = x0 + 0.15 * j;
      const int x = static_cast<int>(xf);
      if (x < 0 || x + 1 >= img.cols) continue;
      const double w = xf - x, v = amp * std::sin(M_PI * j / len);
      std::uint8_t* row = img.ptr<std::uint8_t>(y);
      row[x] = to_dn(row[x] + v * (1.0 - w));
      row[x + 1] = to_dn(row[x + 1] + v * w);
    }
  }
}

StereoPair StereoRenderer::render(const WorldState& state, std::uint64_t frame_id) const {
  StereoPair p;
  render(state, frame_id, p);
  return p;
}

void StereoRenderer::render(const WorldState& state, std::uint64_t frame_id, StereoPair& out) const {
  const std::uint64_t key = splitmix64(static_cast<std::uint64_t>(seed_) * 0x100000001B3ULL ^ frame_id);
  render_one(world_.rig.left, left_cache_, state, key, frame_id, 0, out.left);
  render_one(world_.rig.right, right_cache_, state, splitmix64(key), frame_id, 1, out.right);
}

void StereoRenderer::render_one(const vision::PinholeCamera& cam, const CameraCache& cache, const WorldState& state,
                                std::uint64_t noise_key, std::uint64_t frame_id, int camera, cv::Mat& img) const {
  const vision::ImageSize& size = world_.rig.image;
  if (img.rows != size.height || img.cols != size.width || img.type() != CV_8UC1) {
    img.create(size.height, size.width, CV_8UC1);
  }
  const double th1 = state.true_joints.theta1_rad;
  if (options_.deck.enabled) {
    // Sun shadows: every pipe and bar above the deck casts one. The part of
    // an axis below the deck plane casts none (a stand meets the deck there).
    std::vector<Caster> casters;
    if (options_.light.sun_shadow_factor < 1.0) {
      const double h = options_.deck.height_m;
      auto cast = [&](const Vec3& p, const Vec3& q, double r) {
        Vec3 a = p, b = q;
        if (a.z() < h && b.z() < h) return;
        if (a.z() < h) a = a + (h - a.z()) / (b.z() - a.z()) * (b - a);
        if (b.z() < h) b = b + (h - b.z()) / (a.z() - b.z()) * (a - b);
        const double len = (b - a).norm();
        if (len > 1e-6) casters.push_back({a, (b - a) / len, len, r});
      };
      for (const ClutterPipe& k : state.racked) cast(k.segment.bottom_m, k.segment.top_m(), 0.5 * k.segment.diameter_m);
      for (const PipeState& p : state.pipes) {
        if (p.visible) cast(p.segment.bottom_m, p.segment.top_m(), 0.5 * p.segment.diameter_m);
      }
      if (options_.draw_rig_clutter) {
        for (const Bar& b : rig_clutter_) cast(b.a_m, b.b_m, b.half_width_m);
      }
    }
    paint_deck(cache, th1, casters, img);
  } else {
    cache.background.copyTo(img);
  }
  auto to1 = [th1](const Vec3& p0) { return vision::base_to_torso(th1, p0); };
  // Light from above, behind the cameras and a little to the left.
  const Vec3 light1 = to1(Vec3(-0.4, -0.5, 0.75).normalized());

  std::vector<Tube> tubes;
  auto add_pipe = [&](const PipeSegment& s) {
    tubes.push_back({to1(s.bottom_m), to1(s.top_m()), 0.5 * s.diameter_m, s.albedo, true, Vec3::Zero()});
  };
  for (const ClutterPipe& c : state.racked) add_pipe(c.segment);
  if (options_.draw_rig_clutter) {
    for (const Bar& b : rig_clutter_) {
      tubes.push_back({to1(b.a_m), to1(b.b_m), b.half_width_m, b.albedo, b.round, to1(Vec3::UnitZ())});
    }
  }
  if (state.led_tool_mounted) {
    // The dark plate behind the LEDs: from the gripper plane up, facing the cameras.
    const Vec3 g = state.true_gripper_p0;
    const LedTool& tool = world_.tool;
    tubes.push_back({to1(g), to1(g + Vec3(0, 0, tool.plate_height_m)), 0.5 * tool.plate_width_m, 0.06, false,
                     to1(Vec3::UnitX())});
  }
  // The target pipe's finish: its level against the deck, patches seeded per
  // pipe, a highlight, a tool joint.
  const PipeFinish& f = options_.finish;
  std::vector<std::vector<Patch>> patches(state.pipes.size());
  std::vector<Finish> finishes(state.pipes.size());
  for (std::size_t k = 0; k < state.pipes.size(); ++k) {
    const PipeState& p = state.pipes[k];
    if (!p.visible) continue;
    PipeSegment seg = p.segment;
    if (f.level_to_deck > 0.0) {
      // Lambert shading averages about 0.93 of the albedo across the band here.
      const double deck = options_.deck.enabled ? options_.deck.level_dn : options_.background_dn;
      seg.albedo = std::clamp(f.level_to_deck * deck / (255.0 * 0.93), 0.0, 1.0);
    }
    if (f.patches > 0) {
      std::mt19937_64 rng(splitmix64(seed_ * 7919ULL + p.id));
      std::uniform_real_distribution<double> ua(0.5, seg.length_m - 0.5), ul(0.08, 0.45), u01(0.0, 1.0);
      for (int i = 0; i < f.patches; ++i) {
        const double a0 = ua(rng), len = ul(rng);
        float lo = -1.0f, hi = 1.0f;
        if (u01(rng) < 0.6) {  // a splash on one side, not the whole girth
          const double c = 2.0 * u01(rng) - 1.0;
          lo = static_cast<float>(std::max(-1.0, c - 0.5));
          hi = static_cast<float>(std::min(1.0, c + 0.5));
        }
        patches[k].push_back({a0, a0 + len, lo, hi, f.patch_level * (0.7 + 0.6 * u01(rng))});
      }
    }
    finishes[k].specular_dn = f.specular_dn;
    finishes[k].patches = patches[k].empty() ? nullptr : &patches[k];
    const bool fancy = f.specular_dn > 0.0 || !patches[k].empty();
    tubes.push_back({to1(seg.bottom_m), to1(seg.top_m()), 0.5 * seg.diameter_m, seg.albedo, true, Vec3::Zero(), 0.0,
                     fancy ? &finishes[k] : nullptr});
    if (f.tool_joint_length_m > 0.0 && std::abs(seg.axis_dir.z()) > 1e-6) {
      const double at_plane = -seg.bottom_m.z() / seg.axis_dir.z();
      const Vec3 a = seg.bottom_m + (at_plane + f.tool_joint_height_m) * seg.axis_dir;
      const Vec3 b = a + f.tool_joint_length_m * seg.axis_dir;
      tubes.push_back({to1(a), to1(b), 0.5 * seg.diameter_m * f.tool_joint_scale, seg.albedo, true, Vec3::Zero(), 0.0,
                       nullptr, 0.01});
    }
  }
  for (Tube& t : tubes) t.depth_m = cam.to_camera(0.5 * (t.a1 + t.b1)).z() - t.depth_bias_m;
  // Far to near; the stable sort keeps the plate behind a held pipe at equal depth.
  std::stable_sort(tubes.begin(), tubes.end(), [](const Tube& a, const Tube& b) { return a.depth_m > b.depth_m; });

  Painter painter(cam, size, cache, img, light1);
  // The gripper marker, drawn at its depth among the tubes so that a pipe
  // nearer the camera hides it; not while the calibration tool's LEDs are
  // lit (their detection sees only the tool).
  const bool marker = world_.marker.enabled && !(state.led_tool_mounted && state.leds_on);
  const Vec3 marker1 = to1(true_marker_point(world_.robot, world_.marker, state.true_joints, state.true_gripper_p0));
  const double marker_depth = cam.to_camera(marker1).z();
  bool marker_drawn = !marker;
  for (const Tube& t : tubes) {
    if (!marker_drawn && t.depth_m < marker_depth) {
      painter.led(marker1, world_.tool.led_radius_m, options_.led_peak_dn, options_.led_bloom_dn);
      marker_drawn = true;
    }
    painter.tube(t);
  }
  if (!marker_drawn) painter.led(marker1, world_.tool.led_radius_m, options_.led_peak_dn, options_.led_bloom_dn);
  if (state.led_tool_mounted && state.leds_on) {
    for (const Vec3& p0 : state.true_led_points_m) {
      painter.led(to1(p0), world_.tool.led_radius_m, options_.led_peak_dn, options_.led_bloom_dn);
    }
  }

  apply_light(cache, th1, frame_id, camera, img);
  if (options_.rain.streaks > 0) add_rain(noise_key ^ 0xA5A5A5A5ULL, img);
  if (options_.motion_blur_px >= 2.0) {
    const int k = static_cast<int>(std::lround(options_.motion_blur_px));
    cv::blur(img, img, cv::Size(k, 1));
  }
  if (options_.noise_sigma_dn > 0.0) {
    const std::size_t offset = noise_key % 65536;
    const std::int8_t* noise = noise_table_.data() + offset;
    for (int y = 0; y < size.height; ++y) {
      std::uint8_t* row = img.ptr<std::uint8_t>(y);
      const std::int8_t* nrow = noise + static_cast<std::size_t>(y) * size.width;
      add_noise(row, nrow, size.width);
    }
  }
}

}  // namespace tdh::sim

namespace tdh::sim {

RenderOptions load_render_options(const std::string& scenario_file) {
  using config::YamlReader;
  RenderOptions o;
  const YamlReader root = YamlReader::load_file(scenario_file);
  const auto r = root.optional_child("render");
  if (!r) return o;
  r->reject_unknown_keys({"noise_sigma_dn", "vignetting", "motion_blur_px", "background_dn", "rig_clutter", "deck",
                          "pipe_finish", "light", "rain"});
  o.noise_sigma_dn = r->get_or<double>("noise_sigma_dn", o.noise_sigma_dn, {0.0, 20.0});
  o.vignetting = r->get_or<double>("vignetting", o.vignetting, {0.0, 0.9});
  o.motion_blur_px = r->get_or<double>("motion_blur_px", o.motion_blur_px, {0.0, 30.0});
  o.background_dn = r->get_or<double>("background_dn", o.background_dn, {1.0, 255.0});
  o.draw_rig_clutter = r->get_or<bool>("rig_clutter", o.draw_rig_clutter);
  if (auto d = r->optional_child("deck")) {
    d->reject_unknown_keys({"height_m", "level_dn", "texture", "plank_width_m", "seam_width_m", "seam_level",
                            "plank_spread", "grating_pitch_m", "grating_gap_m", "gap_level", "stains", "stain_level",
                            "painted_lines", "paint_level"});
    DeckOptions& k = o.deck;
    k.enabled = true;
    k.height_m = d->get_or<double>("height_m", k.height_m, {-10.0, -0.2});
    k.level_dn = d->get_or<double>("level_dn", k.level_dn, {1.0, 255.0});
    if (d->has("texture")) {
      const std::string t = d->get_enum("texture", {"plain", "planks", "grating"});
      k.texture = t == "planks" ? DeckTexture::planks : t == "grating" ? DeckTexture::grating : DeckTexture::plain;
    }
    k.plank_width_m = d->get_or<double>("plank_width_m", k.plank_width_m, {0.05, 1.0});
    k.seam_width_m = d->get_or<double>("seam_width_m", k.seam_width_m, {0.0, 0.1});
    k.seam_level = d->get_or<double>("seam_level", k.seam_level, {0.0, 1.0});
    k.plank_spread = d->get_or<double>("plank_spread", k.plank_spread, {0.0, 0.5});
    k.grating_pitch_m = d->get_or<double>("grating_pitch_m", k.grating_pitch_m, {0.01, 0.5});
    k.grating_gap_m = d->get_or<double>("grating_gap_m", k.grating_gap_m, {0.0, k.grating_pitch_m});
    k.gap_level = d->get_or<double>("gap_level", k.gap_level, {0.0, 1.0});
    k.stains = d->get_or<int>("stains", k.stains, {0, 50});
    k.stain_level = d->get_or<double>("stain_level", k.stain_level, {0.0, 1.0});
    k.painted_lines = d->get_or<int>("painted_lines", k.painted_lines, {0, 20});
    k.paint_level = d->get_or<double>("paint_level", k.paint_level, {0.0, 3.0});
  }
  if (auto f = r->optional_child("pipe_finish")) {
    f->reject_unknown_keys({"level_to_deck", "specular_dn", "tool_joint", "patches", "patch_level"});
    PipeFinish& k = o.finish;
    k.level_to_deck = f->get_or<double>("level_to_deck", k.level_to_deck, {0.0, 1.0});
    k.specular_dn = f->get_or<double>("specular_dn", k.specular_dn, {0.0, 255.0});
    if (auto t = f->optional_child("tool_joint")) {
      t->reject_unknown_keys({"height_m", "length_m", "diameter_scale"});
      k.tool_joint_height_m = t->get_or<double>("height_m", k.tool_joint_height_m, {-3.0, 5.0});
      k.tool_joint_length_m = t->get_or<double>("length_m", 0.3, {0.05, 2.0});
      k.tool_joint_scale = t->get_or<double>("diameter_scale", k.tool_joint_scale, {1.0, 2.5});
    }
    k.patches = f->get_or<int>("patches", k.patches, {0, 40});
    k.patch_level = f->get_or<double>("patch_level", k.patch_level, {0.1, 10.0});
  }
  if (auto l = r->optional_child("light")) {
    l->reject_unknown_keys({"gradient", "shadow", "sun", "night", "exposure"});
    LightOptions& k = o.light;
    k.gradient = l->get_or<double>("gradient", k.gradient, {-0.9, 0.9});
    if (auto s = l->optional_child("shadow")) {
      s->reject_unknown_keys({"factor", "width_m", "angle_deg", "offset_m"});
      k.shadow_factor = s->get_or<double>("factor", 0.45, {0.0, 1.0});
      k.shadow_width_m = s->get_or<double>("width_m", k.shadow_width_m, {0.01, 5.0});
      k.shadow_angle_deg = s->get_or<double>("angle_deg", k.shadow_angle_deg, {-90.0, 90.0});
      k.shadow_offset_m = s->get_or<double>("offset_m", k.shadow_offset_m, {-10.0, 10.0});
    }
    if (auto u = l->optional_child("sun")) {
      u->reject_unknown_keys({"shadow_factor", "elevation_deg", "azimuth_deg", "diameter_deg"});
      k.sun_shadow_factor = u->get_or<double>("shadow_factor", 0.5, {0.0, 1.0});
      k.sun_elevation_deg = u->get_or<double>("elevation_deg", k.sun_elevation_deg, {5.0, 90.0});
      k.sun_azimuth_deg = u->get_or<double>("azimuth_deg", k.sun_azimuth_deg, {-360.0, 360.0});
      k.sun_diameter_deg = u->get_or<double>("diameter_deg", k.sun_diameter_deg, {0.0, 5.0});
    }
    if (auto n = l->optional_child("night")) {
      n->reject_unknown_keys({"base", "hot_spot_gain", "hot_spot", "radius"});
      k.night = true;
      k.night_base = n->get_or<double>("base", k.night_base, {0.0, 1.0});
      k.hot_spot_gain = n->get_or<double>("hot_spot_gain", k.hot_spot_gain, {0.1, 5.0});
      if (n->has("hot_spot")) {
        const auto v = n->get_doubles("hot_spot", 2);
        k.hot_spot = Vec2(v[0], v[1]);
      }
      k.hot_spot_radius = n->get_or<double>("radius", k.hot_spot_radius, {0.02, 5.0});
    }
    if (auto e = l->optional_child("exposure")) {
      e->reject_unknown_keys({"amplitude", "period_s", "frame_rate_hz"});
      k.exposure_amplitude = e->get_or<double>("amplitude", k.exposure_amplitude, {0.0, 0.9});
      k.exposure_period_s = e->get_or<double>("period_s", k.exposure_period_s, {0.1, 600.0});
      k.frame_rate_hz = e->get_or<double>("frame_rate_hz", k.frame_rate_hz, {1.0, 1000.0});
    }
  }
  if (auto n = r->optional_child("rain")) {
    n->reject_unknown_keys({"streaks", "level_dn"});
    o.rain.streaks = n->get_or<int>("streaks", o.rain.streaks, {0, 2000});
    o.rain.level_dn = n->get_or<double>("level_dn", o.rain.level_dn, {0.0, 255.0});
  }
  return o;
}

}  // namespace tdh::sim
