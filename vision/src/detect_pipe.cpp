#include "tdh/vision/detect_pipe.hpp"

#include <algorithm>
#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace tdh::vision {

WidthTable::WidthTable(const ImageSize& image, int bin)
    : bin_px(bin),
      cols((image.width + bin - 1) / bin),
      rows((image.height + bin - 1) / bin),
      min_px(static_cast<std::size_t>(cols) * rows, 1e9f),
      max_px(static_cast<std::size_t>(cols) * rows, -1.0f) {}

std::size_t WidthTable::index(double x, double y) const {
  const int c = std::clamp(static_cast<int>(x) / bin_px, 0, cols - 1);
  const int r = std::clamp(static_cast<int>(y) / bin_px, 0, rows - 1);
  return static_cast<std::size_t>(r) * cols + c;
}

float WidthTable::overall_min() const {
  float m = 1e9f;
  for (std::size_t i = 0; i < min_px.size(); ++i) {
    if (min_px[i] <= max_px[i]) m = std::min(m, min_px[i]);
  }
  return m;
}

float WidthTable::overall_max() const {
  float m = -1.0f;
  for (std::size_t i = 0; i < max_px.size(); ++i) {
    if (min_px[i] <= max_px[i]) m = std::max(m, max_px[i]);
  }
  return m;
}

double left_edge_subpixel(const std::uint8_t* row, int x0, int x1, double bg, double dark) {
  const double inv = 1.0 / (bg - dark);
  double covered = 0.0;
  for (int x = x0; x <= x1; ++x) covered += std::clamp((bg - row[x]) * inv, 0.0, 1.0);
  return x1 + 0.5 - covered;
}

double right_edge_subpixel(const std::uint8_t* row, int x0, int x1, double bg, double dark) {
  const double inv = 1.0 / (bg - dark);
  double covered = 0.0;
  for (int x = x0; x <= x1; ++x) covered += std::clamp((bg - row[x]) * inv, 0.0, 1.0);
  return x0 - 0.5 + covered;
}

namespace {

// The first x in [from, W) whose pixel is at or above t (bright = true) or
// below it (bright = false); W when there is none. Sixteen pixels per step
// with SSE2 where available: a row is mostly long runs of one kind.
inline int find_pixel(const std::uint8_t* row, int from, int W, std::uint8_t t, bool bright) {
  int x = from;
#if defined(__SSE2__)
  const __m128i tv = _mm_set1_epi8(static_cast<char>(t));
  for (; x + 16 <= W; x += 16) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x));
    // Bit i set where row[x + i] >= t (max(v, t) == v).
    const unsigned at_least = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_max_epu8(v, tv), v)));
    const unsigned hit = bright ? at_least : (~at_least & 0xFFFFu);
    if (hit != 0) return x + __builtin_ctz(hit);
  }
#endif
  for (; x < W; ++x) {
    if ((row[x] >= t) == bright) return x;
  }
  return W;
}

}  // namespace

BandScan scan_dark_bands(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg) {
  BandScan out;
  scan_dark_bands(img, widths, cfg, out);
  return out;
}

void scan_dark_bands(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg, BandScan& out) {
  out.points.clear();
  out.edges.clear();
  out.rows_scanned = 0;
  out.threshold_dn = 0;
  if (img.empty() || img.type() != CV_8UC1) {
    out.exposure = ExposureVerdict::no_contrast;
    return;
  }
  const ExposureStats stats = exposure_stats(img);
  out.exposure = judge_exposure(stats, cfg.exposure);
  if (out.exposure != ExposureVerdict::ok) return;
  // Half way between the dark and the bright end of the histogram: the
  // bright end is the backdrop even when dark clutter fills most of the view.
  const int thr = std::min(stats.p98 - cfg.min_contrast_dn, (stats.p02 + stats.p98) / 2);
  out.threshold_dn = thr;
  if (thr <= 0) return;
  const std::uint8_t t8 = static_cast<std::uint8_t>(thr);
  const int W = img.cols;
  const double wmin = widths.overall_min();
  const double wmax = widths.overall_max();
  if (wmax < 0.0) return;
  const int step = std::max(1, cfg.row_step);
  constexpr int kEdge = 2;  // edge window: kEdge px either side of the crossing
  for (int y = 0; y < img.rows; y += step) {
    ++out.rows_scanned;
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    int x = 0;
    while (x < W) {
      x = find_pixel(row, x, W, t8, false);
      if (x >= W) break;
      const int a = x;  // first dark pixel
      x = find_pixel(row, x, W, t8, true);
      const int b = x;  // first bright pixel after the run
      const int w = b - a;
      if (w < 2 * kEdge + 2) continue;
      const bool left_in = a >= kEdge + 3;
      const bool right_in = b <= W - kEdge - 3;
      if (left_in && right_in && w + 2 < wmin) continue;
      // Background beside each edge and the band's own level next to each edge.
      const double bg_l = left_in ? 0.5 * (row[a - kEdge - 1] + row[a - kEdge - 2]) : 0.0;
      const double bg_r = right_in ? 0.5 * (row[b + kEdge] + row[b + kEdge + 1]) : 0.0;
      const double in_l = 0.5 * (row[a + kEdge] + row[a + kEdge + 1]);
      const double in_r = 0.5 * (row[b - kEdge - 1] + row[b - kEdge - 2]);
      const bool left_ok = left_in && bg_l - in_l >= cfg.min_contrast_dn;
      const bool right_ok = right_in && bg_r - in_r >= cfg.min_contrast_dn;
      if (!left_ok || !right_ok || w - 2 > wmax) {
        if (left_ok && in_l <= cfg.max_band_to_background * bg_l) {
          out.edges.push_back({Vec2(left_edge_subpixel(row, a - kEdge, a + kEdge - 1, bg_l, in_l), y), +1});
        }
        if (right_ok && in_r <= cfg.max_band_to_background * bg_r) {
          out.edges.push_back({Vec2(right_edge_subpixel(row, b - kEdge, b + kEdge - 1, bg_r, in_r), y), -1});
        }
        continue;
      }
      int inner = 0;
      for (int k = a + kEdge; k < b - kEdge; ++k) inner += row[k];
      const double bg = 0.5 * (bg_l + bg_r);
      const double darkness = inner / (static_cast<double>(b - a - 2 * kEdge) * bg);
      if (darkness > cfg.max_band_to_background) continue;
      const double el = left_edge_subpixel(row, a - kEdge, a + kEdge - 1, bg_l, in_l);
      const double er = right_edge_subpixel(row, b - kEdge, b + kEdge - 1, bg_r, in_r);
      const double width = er - el;
      const double cx = 0.5 * (el + er);
      if (!widths.fits(cx, y, width)) continue;
      out.points.push_back({Vec2(cx, y), width, static_cast<float>(darkness)});
    }
  }
}

}  // namespace tdh::vision
