#include "tdh/vision/detect_leds.hpp"

#include <algorithm>
#include <cmath>

namespace tdh::vision {

const char* to_string(LedMatchStatus s) {
  switch (s) {
    case LedMatchStatus::ok: return "ok";
    case LedMatchStatus::no_leds: return "no LED in one image";
    case LedMatchStatus::count_mismatch: return "not the expected number of LEDs";
    case LedMatchStatus::ambiguous: return "ambiguous LED correspondence";
    case LedMatchStatus::order_mismatch: return "LED pairs break the order on the bar";
    case LedMatchStatus::overflow: return "too many bright spots";
  }
  return "unknown";
}

namespace {

// Maximum of 16 consecutive bytes; written so that the compiler vectorises it.
inline std::uint8_t max16(const std::uint8_t* p) {
  std::uint8_t m = 0;
  for (int i = 0; i < 16; ++i) m = std::max(m, p[i]);
  return m;
}

struct Component {
  int min_x, max_x, min_y, max_y;
  int area;
  int peak;
  double sw, swx, swy;
};

}  // namespace

LedDetection detect_leds(const cv::Mat& img, const LedDetectorConfig& cfg) {
  LedScratch scratch;
  return detect_leds(img, cfg, scratch);
}

namespace {
// The centroid of the above-threshold core alone is pulled towards the pixel
// grid (only a handful of pixels carry weight). Recompute it over the
// component's box grown by a margin, weighting each pixel by its height above
// the local background (the mean of the window's border ring) less a small
// floor, so the spot's flanks count symmetrically. Falls back to the core
// centroid when the window has no usable signal.
template <typename C>
Vec2 refine_centroid(const cv::Mat& img, const C& c, const Vec2& core) {
  constexpr int kMargin = 3;
  const int x0 = std::max(0, c.min_x - kMargin), x1 = std::min(img.cols - 1, c.max_x + kMargin);
  const int y0 = std::max(0, c.min_y - kMargin), y1 = std::min(img.rows - 1, c.max_y + kMargin);
  double ring = 0.0;
  int n_ring = 0;
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    for (int x = x0; x <= x1; ++x) {
      if (y == y0 || y == y1 || x == x0 || x == x1) {
        ring += row[x];
        ++n_ring;
      }
    }
  }
  if (n_ring == 0) return core;
  const double floor_dn = ring / n_ring + 0.05 * (c.peak - ring / n_ring);
  double sw = 0.0, swx = 0.0, swy = 0.0;
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    for (int x = x0; x <= x1; ++x) {
      const double w = row[x] - floor_dn;
      if (w <= 0.0) continue;
      sw += w;
      swx += w * x;
      swy += w * y;
    }
  }
  if (!(sw > 0.0)) return core;
  return {swx / sw, swy / sw};
}
}  // namespace

LedDetection detect_leds(const cv::Mat& img, const LedDetectorConfig& cfg, LedScratch& scratch) {
  LedDetection out;
  if (img.empty() || img.type() != CV_8UC1) return out;
  const int W = img.cols;
  const int H = img.rows;
  const std::uint8_t thr = static_cast<std::uint8_t>(std::clamp(cfg.threshold_dn, 0, 254));
  // Visited marks only for pixels above the threshold, kept sparse: the
  // touched indices are cleared at the end instead of the whole mask.
  std::vector<std::uint8_t>& visited = scratch.visited;
  if (visited.size() != static_cast<std::size_t>(W) * H) visited.assign(static_cast<std::size_t>(W) * H, 0);
  std::vector<int>& touched = scratch.touched;
  std::vector<int>& stack = scratch.stack;
  struct Clear {
    std::vector<std::uint8_t>& v;
    std::vector<int>& t;
    ~Clear() {
      for (int i : t) v[static_cast<std::size_t>(i)] = 0;
      t.clear();
    }
  } clear{visited, touched};
  std::vector<Component> comps;
  int n_components = 0;

  for (int y = 0; y < H; ++y) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    int x = 0;
    while (x < W) {
      if (x + 16 <= W && max16(row + x) <= thr) {
        x += 16;
        continue;
      }
      if (row[x] <= thr || visited[static_cast<std::size_t>(y) * W + x]) {
        ++x;
        continue;
      }
      // Flood fill the 8-connected component of above-threshold pixels.
      ++n_components;
      if (n_components > cfg.max_candidates) {
        out.blobs.clear();
        out.overflow = true;
        return out;
      }
      Component c{x, x, y, y, 0, 0, 0.0, 0.0, 0.0};
      stack.clear();
      stack.push_back(y * W + x);
      visited[static_cast<std::size_t>(y) * W + x] = 1;
      touched.push_back(y * W + x);
      while (!stack.empty()) {
        const int idx = stack.back();
        stack.pop_back();
        const int py = idx / W;
        const int px = idx - py * W;
        const int v = img.ptr<std::uint8_t>(py)[px];
        // Weight by the height above the threshold: weights fall continuously
        // to zero at the component's border, so the centroid does not jump
        // when a border pixel crosses the threshold.
        const double w = v - thr;
        c.sw += w;
        c.swx += w * px;
        c.swy += w * py;
        ++c.area;
        c.peak = std::max(c.peak, v);
        c.min_x = std::min(c.min_x, px);
        c.max_x = std::max(c.max_x, px);
        c.min_y = std::min(c.min_y, py);
        c.max_y = std::max(c.max_y, py);
        if (c.area > cfg.max_area_px * 4) continue;  // keep counting bounded; refused below anyway
        for (int dy = -1; dy <= 1; ++dy) {
          const int ny = py + dy;
          if (ny < 0 || ny >= H) continue;
          const std::uint8_t* nrow = img.ptr<std::uint8_t>(ny);
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = px + dx;
            if (nx < 0 || nx >= W) continue;
            const std::size_t nidx = static_cast<std::size_t>(ny) * W + nx;
            if (nrow[nx] > thr && !visited[nidx]) {
              visited[nidx] = 1;
              touched.push_back(static_cast<int>(nidx));
              stack.push_back(static_cast<int>(nidx));
            }
          }
        }
      }
      comps.push_back(c);
      ++x;
    }
  }

  for (const Component& c : comps) {
    const int bw = c.max_x - c.min_x + 1;
    const int bh = c.max_y - c.min_y + 1;
    const double aspect = static_cast<double>(std::max(bw, bh)) / std::min(bw, bh);
    const double fill = static_cast<double>(c.area) / (bw * bh);
    const bool touches_border = c.min_x == 0 || c.min_y == 0 || c.max_x == W - 1 || c.max_y == H - 1;
    if (c.area < cfg.min_area_px || c.area > cfg.max_area_px || aspect > cfg.max_aspect || fill < cfg.min_fill ||
        touches_border || c.sw <= 0.0) {
      ++out.rejected_shape;
      continue;
    }
    out.blobs.push_back({refine_centroid(img, c, Vec2(c.swx / c.sw, c.swy / c.sw)), c.area, c.peak});
  }
  std::sort(out.blobs.begin(), out.blobs.end(),
            [](const LedBlob& a, const LedBlob& b) { return a.centre_px.y() < b.centre_px.y(); });
  return out;
}

LedMatch match_leds(const LedDetection& left, const LedDetection& right, const LedMatchConfig& cfg) {
  LedMatch m;
  if (left.overflow || right.overflow) {
    m.status = LedMatchStatus::overflow;
    return m;
  }
  if (left.blobs.empty() || right.blobs.empty()) {
    m.status = LedMatchStatus::no_leds;
    return m;
  }
  const std::size_t n = left.blobs.size();
  if (cfg.expected_leds > 0 && (n != static_cast<std::size_t>(cfg.expected_leds) ||
                                right.blobs.size() != static_cast<std::size_t>(cfg.expected_leds))) {
    m.status = LedMatchStatus::count_mismatch;
    return m;
  }
  // Each left blob must have exactly one right blob in its epipolar band and
  // disparity window, and no right blob may be claimed twice.
  std::vector<int> partner(n, -1);
  std::vector<int> claimed(right.blobs.size(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2& l = left.blobs[i].centre_px;
    int found = -1;
    int count = 0;
    for (std::size_t j = 0; j < right.blobs.size(); ++j) {
      const Vec2& r = right.blobs[j].centre_px;
      const double disparity = l.x() - r.x();
      if (std::abs(l.y() - r.y()) <= cfg.max_dy_px && disparity >= cfg.min_disparity_px &&
          disparity <= cfg.max_disparity_px) {
        found = static_cast<int>(j);
        ++count;
      }
    }
    if (count != 1) {
      m.status = LedMatchStatus::ambiguous;
      return m;
    }
    partner[i] = found;
    ++claimed[static_cast<std::size_t>(found)];
  }
  for (int c : claimed) {
    if (c > 1) {
      m.status = LedMatchStatus::ambiguous;
      return m;
    }
  }
  // Blobs are sorted top to bottom in both images; a vertical bar keeps that
  // order in both views, so the partners must be increasing.
  for (std::size_t i = 1; i < n; ++i) {
    if (partner[i] <= partner[i - 1]) {
      m.status = LedMatchStatus::order_mismatch;
      return m;
    }
  }
  if (cfg.expected_leds == 0 && claimed.size() != n) {
    // Unknown LED count: unpaired right blobs make the set ambiguous too.
    m.status = LedMatchStatus::ambiguous;
    return m;
  }
  for (std::size_t i = 0; i < n; ++i) {
    LedPair p;
    p.left_px = left.blobs[i].centre_px;
    p.right_px = right.blobs[static_cast<std::size_t>(partner[i])].centre_px;
    p.bar_index = cfg.expected_leds > 0 ? static_cast<int>(n - 1 - i) : -1;
    m.pairs.push_back(p);
  }
  m.status = LedMatchStatus::ok;
  return m;
}

}  // namespace tdh::vision
