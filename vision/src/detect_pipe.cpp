#include "tdh/vision/detect_pipe.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace tdh::vision {

WidthTable::WidthTable(const ImageSize& image, int bin)
    : bin_px(bin),
      cols((image.width + bin - 1) / bin),
      rows((image.height + bin - 1) / bin),
      min_px(static_cast<std::size_t>(cols) * rows, 1e9f),
      max_px(static_cast<std::size_t>(cols) * rows, -1.0f) {
  if (bin > 0 && (bin & (bin - 1)) == 0) bin_shift = __builtin_ctz(static_cast<unsigned>(bin));
}

int WidthTable::bin_of(int v) const {
  // A shift for a power-of-two bin (the locator's 16 px): a division by a
  // variable is the slowest step of the scan's width test. For v < 0 both
  // give a bin at most 0, which the callers clamp to 0.
  return bin_shift >= 0 && (1 << bin_shift) == bin_px ? v >> bin_shift : v / bin_px;
}

std::size_t WidthTable::index(double x, double y) const {
  const int c = std::clamp(bin_of(static_cast<int>(x)), 0, cols - 1);
  const int r = std::clamp(bin_of(static_cast<int>(y)), 0, rows - 1);
  return static_cast<std::size_t>(r) * cols + c;
}

float WidthTable::overall_min() const {
  float m = 1e9f;
  for (std::size_t i = 0; i < min_px.size(); ++i) {
    if (min_px[i] <= max_px[i]) m = std::min(m, min_px[i]);
  }
  return m;
}

float WidthTable::local_min(int x0, int x1, int y) const {
  const int r = std::clamp(bin_of(y), 0, rows - 1);
  const int c0 = std::clamp(bin_of(x0), 0, cols - 1), c1 = std::clamp(bin_of(x1), 0, cols - 1);
  float m = 1e9f;
  // A select, not a branch: the scan asks this of most runs.
  const float* lo = min_px.data() + static_cast<std::size_t>(r) * cols;
  const float* hi = max_px.data() + static_cast<std::size_t>(r) * cols;
  for (int c = c0; c <= c1; ++c) m = std::min(m, lo[c] <= hi[c] ? lo[c] : 1e9f);
  return m;
}

float WidthTable::overall_max() const {
  float m = -1.0f;
  for (std::size_t i = 0; i < max_px.size(); ++i) {
    if (min_px[i] <= max_px[i]) m = std::max(m, max_px[i]);
  }
  return m;
}

namespace {

// A row's pixels below their block's threshold, one bit each (bit x of
// word x / 64), sixteen pixels per step with SSE2; then the next dark or
// bright pixel from any x is a bit scan. A deck's texture makes many short
// runs per row, and each run asks for two or more of those.
class DarkMask {
 public:
  void build(const std::uint8_t* row, int W, const std::uint8_t* thr) {
    w_ = W;
    words_.assign(static_cast<std::size_t>((W + 63) / 64), 0);
    int x = 0;
#if defined(__SSE2__)
    for (; x + 16 <= W; x += 16) {
      const __m128i tv = _mm_unpacklo_epi64(_mm_set1_epi8(static_cast<char>(thr[x >> 3])),
                                            _mm_set1_epi8(static_cast<char>(thr[(x >> 3) + 1])));
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x));
      const auto at_least = static_cast<std::uint64_t>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_max_epu8(v, tv), v)));
      words_[static_cast<std::size_t>(x >> 6)] |= (~at_least & 0xFFFFu) << (x & 63);
    }
#endif
    for (; x < W; ++x) {
      if (row[x] < thr[x >> 3]) words_[static_cast<std::size_t>(x >> 6)] |= std::uint64_t{1} << (x & 63);
    }
  }
  // The first x in [from, W) that is dark (bright = false) or not (bright
  // = true); W when there is none.
  int next(int from, bool bright) const {
    if (from >= w_) return w_;
    std::size_t i = static_cast<std::size_t>(from >> 6);
    std::uint64_t word = (bright ? ~words_[i] : words_[i]) & (~std::uint64_t{0} << (from & 63));
    while (word == 0) {
      if (++i == words_.size()) return w_;
      word = bright ? ~words_[i] : words_[i];
    }
    return std::min(w_, static_cast<int>(i * 64) + __builtin_ctzll(word));
  }

 private:
  int w_ = 0;
  std::vector<std::uint64_t> words_;
};

// The sum of row[a .. b-1].
inline int sum_bytes(const std::uint8_t* row, int a, int b) {
  int sum = 0;
  int k = a;
#if defined(__SSE2__)
  const __m128i zero = _mm_setzero_si128();
  __m128i acc = zero;
  for (; k + 16 <= b; k += 16)
    acc = _mm_add_epi64(acc, _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + k)), zero));
  if (k + 8 <= b) {  // most runs are narrower than 16 px, or leave 8 or more of them
    acc = _mm_add_epi64(acc, _mm_sad_epu8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(row + k)), zero));
    k += 8;
  }
  sum = _mm_cvtsi128_si32(acc) + _mm_cvtsi128_si32(_mm_srli_si128(acc, 8));
#endif
  for (; k < b; ++k) sum += row[k];
  return sum;
}

constexpr int kEdge = 2;  // edge window: kEdge px either side of the crossing
constexpr int kWidenPasses = 2;  // widenings of a run over its own threshold (scan_dark_bands)

// D(x) = row[x] + row[x+1] + row[x+2] - row[x-3] - row[x-2] - row[x-1] for x
// in [x_lo, x_hi] into D[x - x_lo] (room for 8 more), and in hot[k] a bit
// (two, with SSE2) per x of the block 8k .. 8k+7 where |D| reaches t3.
// Returns the number of blocks. Eight pixels per step with SSE2: every dark
// run of every scanned row goes through it. `row_width` bounds the reads.
int step_profile(const std::uint8_t* row, int row_width, int x_lo, int x_hi, int t3, std::int16_t* D,
                 std::uint16_t* hot) {
  const int m = x_hi - x_lo + 1;
  const int blocks = (m + 7) / 8;
  int x = x_lo;
#if defined(__SSE2__)
  const __m128i zero = _mm_setzero_si128();
  const __m128i hi = _mm_set1_epi16(static_cast<short>(t3 - 1)), lo = _mm_set1_epi16(static_cast<short>(1 - t3));
  auto load8 = [&](int at) {
    return _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(row + at)), zero);
  };
  // A block reads row[x - 3 .. x + 9]; the last one may run past x_hi (its
  // extra lanes are masked off) while that stays inside the row.
  for (int k = 0; k < blocks && x + 9 < row_width; ++k, x += 8) {
    const __m128i r = _mm_add_epi16(_mm_add_epi16(load8(x), load8(x + 1)), load8(x + 2));
    const __m128i l = _mm_add_epi16(_mm_add_epi16(load8(x - 3), load8(x - 2)), load8(x - 1));
    const __m128i d = _mm_sub_epi16(r, l);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(D + (x - x_lo)), d);
    unsigned mask = static_cast<unsigned>(_mm_movemask_epi8(_mm_or_si128(_mm_cmpgt_epi16(d, hi), _mm_cmplt_epi16(d, lo))));
    const int valid = m - 8 * k;
    if (valid < 8) mask &= (1u << (2 * valid)) - 1u;
    hot[k] = static_cast<std::uint16_t>(mask);
  }
#endif
  for (; x <= x_hi; ++x) {
    const int i = x - x_lo;
    const int d = static_cast<int>(row[x]) + row[x + 1] + row[x + 2] - row[x - 3] - row[x - 2] - row[x - 1];
    D[i] = static_cast<std::int16_t>(d);
    if (i % 8 == 0) hot[i / 8] = 0;
    if (d >= t3 || d <= -t3) hot[i / 8] = static_cast<std::uint16_t>(hot[i / 8] | (3u << (2 * (i % 8))));
  }
  return blocks;
}

}  // namespace

bool split_dark_run(const std::uint8_t* row, int row_width, int y, int a, int b, bool left_ok, bool right_ok, double bg_l, double bg_r,
                    const WidthTable& widths, const BandScanConfig& cfg, std::vector<BandPoint>& out) {
  // Internal steps: D(x) = sum(row[x..x+2]) - sum(row[x-3..x-1]), the change
  // across the boundary between x-1 and x, at its local extremum; 4 px inside
  // the run so that the levels either side of a step stay inside it.
  constexpr int kMaxSteps = 8;
  constexpr int kMaxRun = 2048;
  int step_x[kMaxSteps + 2];
  int n = 0;
  step_x[n++] = a;
  const int t3 = 3 * cfg.min_internal_step_dn;
  const int x_lo = a + 4, x_hi = b - 4;  // D is evaluated on [x_lo, x_hi]
  if (x_hi < x_lo || x_hi - x_lo >= kMaxRun) return false;
  std::int16_t D[kMaxRun + 8];
  std::uint16_t hot[kMaxRun / 8 + 1];
  const int blocks = step_profile(row, row_width, x_lo, x_hi, t3, D, hot);
  // Each step is the extremum of its cluster of consecutive same-sign
  // positions where |D| reaches t3 (outside the cluster |D| is smaller).
  int best_i = -1, best_abs = 0, last_i = -2, sign = 0;
  bool textured = false;  // more steps than kMaxSteps: not a few objects side by side
  auto close_cluster = [&] {
    if (best_i >= 0) {
      if (n <= kMaxSteps)
        step_x[n++] = x_lo + best_i;
      else
        textured = true;
    }
    best_i = -1;
  };
  for (int k = 0; k < blocks; ++k) {
    for (unsigned mask = hot[k]; mask != 0;) {
      const int lane = __builtin_ctz(mask) / 2;
      mask &= ~(3u << (2 * lane));
      const int i = 8 * k + lane;
      const int d = D[i];
      const int sg = d > 0 ? 1 : -1;
      if (i != last_i + 1 || sg != sign) close_cluster();
      if (best_i < 0 || std::abs(d) > best_abs) {
        best_i = i;
        best_abs = std::abs(d);
      }
      last_i = i;
      sign = sg;
    }
  }
  close_cluster();
  if (n == 1 || textured) return false;  // one object, or parts that cannot be told apart
  step_x[n++] = b;
  const double bg = bg_l > 0.0 && bg_r > 0.0 ? 0.5 * (bg_l + bg_r) : std::max(bg_l, bg_r);
  if (bg <= 0.0) return false;
  const std::size_t before = out.size();
  auto level = [&](int x0, int x1) {  // mean over [x0, x1)
    return x1 > x0 ? static_cast<double>(sum_bytes(row, x0, x1)) / (x1 - x0) : 0.0;
  };
  // Each boundary's edge once, by the area of its profile between the two
  // levels it separates: as the left edge of the part after it and as the
  // right edge of the part before it. NaN where it is no edge (an outer edge
  // without contrast, an internal step smaller than the floor).
  double left_at[kMaxSteps + 2], right_at[kMaxSteps + 2];
  for (int i = 0; i < n; ++i) {
    left_at[i] = right_at[i] = NAN;
    const int sx = step_x[i];
    if (i == 0) {
      if (left_ok) left_at[i] = left_edge_subpixel(row, sx - kEdge, sx + kEdge - 1, bg_l, 0.5 * (row[sx + kEdge] + row[sx + kEdge + 1]));
    } else if (i == n - 1) {
      if (right_ok) right_at[i] = right_edge_subpixel(row, sx - kEdge, sx + kEdge - 1, bg_r, 0.5 * (row[sx - kEdge - 1] + row[sx - kEdge - 2]));
    } else {
      const double u = 0.5 * (row[sx - 4] + row[sx - 3]), v = 0.5 * (row[sx + 2] + row[sx + 3]);
      if (std::abs(u - v) >= cfg.min_internal_step_dn) {
        left_at[i] = left_edge_subpixel(row, sx - 2, sx + 1, u, v);
        right_at[i] = right_edge_subpixel(row, sx - 2, sx + 1, v, u);
      }
    }
  }
  // The band between boundaries i < j, if it is one: both its edges, darker
  // than the background by the floor, and of a width that fits here.
  auto band_between = [&](int i, int j, BandPoint& p) {
    const int s0 = step_x[i], s1 = step_x[j];
    if (s1 - s0 < 2 * kEdge + 2 || std::isnan(left_at[i]) || std::isnan(right_at[j])) return false;
    const double inner = level(s0 + kEdge, s1 - kEdge);
    if (bg - inner < cfg.min_contrast_dn) return false;  // a lighter part between darker ones
    const double width = right_at[j] - left_at[i];
    const double cx = 0.5 * (left_at[i] + right_at[j]);
    if (!(width > 0.0) || !widths.fits(cx, y, width)) return false;
    p = {Vec2(cx, y), width, static_cast<float>(inner / bg), static_cast<float>(inner)};
    return true;
  };
  for (int i = 0; i + 1 < n; ++i) {
    BandPoint p;
    if (band_between(i, i + 1, p)) out.push_back(p);
  }
  return out.size() > before;
}

BandScan scan_dark_bands(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg) {
  BandScan out;
  scan_dark_bands(img, widths, cfg, out);
  return out;
}

namespace {

// d[r] = max(a[r], b[r]) (or min) for r < n, sixteen at a time with SSE2.
inline void extreme_of(std::uint8_t* d, const std::uint8_t* a, const std::uint8_t* b, std::size_t n, bool max) {
  std::size_t r = 0;
#if defined(__SSE2__)
  for (; r + 16 <= n; r += 16) {
    const __m128i va = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + r));
    const __m128i vb = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + r));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(d + r), max ? _mm_max_epu8(va, vb) : _mm_min_epu8(va, vb));
  }
#endif
  for (; r < n; ++r) d[r] = max ? std::max(a[r], b[r]) : std::min(a[r], b[r]);
}

// The local thresholds: 8x8 block means (from every fourth row: plenty for a
// mean, a quarter of the reads), then per block row the brightest and the
// darkest mean within `reach` blocks either side: the background a band here
// stands against and the band itself. The threshold lies the configured share
// of the way from the one to the other, at least the contrast floor below
// the background. Horizontal reach only: a shadow's edge across the rows then
// disturbs one block row, not a square of them.
void local_thresholds(const cv::Mat& img, int reach, const BandScanConfig& cfg, BandScan& out) {
  constexpr int B = BandScan::kBlock;
  const int W = img.cols, H = img.rows;
  const int bc = (W + B - 1) / B, br = (H + B - 1) / B;
  out.block_cols = bc;
  out.block_rows = br;
  static thread_local std::vector<int> sums;  // per block of the block row
  static thread_local std::vector<std::uint8_t> means;
  sums.resize(static_cast<std::size_t>(bc));
  means.resize(static_cast<std::size_t>(bc) * br);
  for (int r = 0; r < br; ++r) {
#if defined(__SSE2__)
    if ((r + 1) * B <= H && B == 8) {
      // A full block row: two sampled rows, y and y + 4. Their SADs added
      // give each 8-pixel block's sum of 16 pixels directly, and the mean is
      // that over 16; the last block of a row narrower than 8 px is summed
      // on its own. The same integers as the general path below.
      const std::uint8_t* row0 = img.ptr<std::uint8_t>(r * B);
      const std::uint8_t* row1 = img.ptr<std::uint8_t>(r * B + 4);
      std::uint8_t* const mrow = means.data() + static_cast<std::size_t>(r) * bc;
      const __m128i zero = _mm_setzero_si128();
      int x = 0;
      for (; x + 16 <= W; x += 16) {
        const __m128i s0 = _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row0 + x)), zero);
        const __m128i s1 = _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row1 + x)), zero);
        const __m128i sum = _mm_srli_epi64(_mm_add_epi64(s0, s1), 4);
        mrow[x >> 3] = static_cast<std::uint8_t>(_mm_cvtsi128_si32(sum));
        mrow[(x >> 3) + 1] = static_cast<std::uint8_t>(_mm_cvtsi128_si32(_mm_srli_si128(sum, 8)));
      }
      for (; x < W; x += B) {  // what is left of the row, block by block
        const int e = std::min(W, x + B);
        int sum = 0;
        for (int k = x; k < e; ++k) sum += row0[k] + row1[k];
        const int n = 2 * (e - x);
        mrow[x >> 3] = static_cast<std::uint8_t>(n == 16 ? sum >> 4 : sum / n);
      }
      continue;
    }
#endif
    std::fill(sums.begin(), sums.end(), 0);
    int nrows = 0;
    for (int y = r * B; y < std::min(H, (r + 1) * B); y += 4, ++nrows) {
      const std::uint8_t* row = img.ptr<std::uint8_t>(y);
      int x = 0;
#if defined(__SSE2__)
      // Sixteen pixels, two blocks, per step: the sum of absolute
      // differences against zero is each half's sum.
      const __m128i zero = _mm_setzero_si128();
      for (; x + 16 <= W; x += 16) {
        const __m128i sad = _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x)), zero);
        sums[static_cast<std::size_t>(x >> 3)] += _mm_cvtsi128_si32(sad);
        sums[static_cast<std::size_t>(x >> 3) + 1] += _mm_cvtsi128_si32(_mm_srli_si128(sad, 8));
      }
#endif
      for (; x < W; ++x) sums[static_cast<std::size_t>(x >> 3)] += row[x];
    }
    // A full block of two sampled rows sums 16 pixels: a shift, not a
    // division, for all but the last block of a row and the last block row.
    // (Raw pointers: a byte store may alias anything, and through the
    // vectors the compiler would reload their data pointers after each.)
    std::uint8_t* const mrow = means.data() + static_cast<std::size_t>(r) * bc;
    const int* const srow = sums.data();
    for (int c = 0; c < bc; ++c) {
      const int n = (std::min(W, (c + 1) * B) - c * B) * nrows;
      const int sum = srow[c];
      mrow[c] = static_cast<std::uint8_t>(n == 16 ? sum >> 4 : sum / std::max(1, n));
    }
  }
  out.threshold_map.resize(means.size());
  out.background_map.resize(means.size());
  const double share = std::clamp(cfg.threshold_share, 0.05, 0.95);
  // The brightest and darkest mean within `reach` blocks either side, for
  // every block of a row at three comparisons each (van Herk / Gil-Werman:
  // running extremes forward and backward within segments of the window's
  // length, the window's extreme the larger of one backward and one forward
  // value). The rows are padded with the neutral value at both ends, so a
  // window cut by the border takes what lies inside. Every block row at
  // once: the arrays hold one column of block means after another, so each
  // step of the running extremes is one vector operation over the block
  // rows, not a chain of dependent scalar ones along a row.
  const int win = 2 * reach + 1;
  const int padded = ((bc + 2 * reach + win - 1) / win) * win;
  const auto R = static_cast<std::size_t>(br);
  static thread_local std::vector<std::uint8_t> pad_hi, pad_lo, fwd_hi, bwd_hi, fwd_lo, bwd_lo;
  for (auto* v : {&pad_hi, &pad_lo, &fwd_hi, &bwd_hi, &fwd_lo, &bwd_lo}) v->resize(static_cast<std::size_t>(padded) * R);
  std::fill(pad_hi.begin(), pad_hi.end(), 0);
  std::fill(pad_lo.begin(), pad_lo.end(), 255);
  for (int r = 0; r < br; ++r) {
    const std::uint8_t* m = means.data() + static_cast<std::size_t>(r) * bc;
    std::uint8_t* const ph = pad_hi.data();
    std::uint8_t* const pl = pad_lo.data();
    for (int c = 0; c < bc; ++c) {
      const std::size_t u = static_cast<std::size_t>(c + reach) * R + static_cast<std::size_t>(r);
      ph[u] = m[c];
      pl[u] = m[c];
    }
  }
  {
    std::uint8_t* const ph = pad_hi.data();
    std::uint8_t* const pl = pad_lo.data();
    std::uint8_t* const fh = fwd_hi.data();
    std::uint8_t* const fl = fwd_lo.data();
    std::uint8_t* const bh = bwd_hi.data();
    std::uint8_t* const bl = bwd_lo.data();
    for (int s0 = 0; s0 < padded; s0 += win) {
      const int e = s0 + win - 1;
      const std::size_t a0 = static_cast<std::size_t>(s0) * R, e0 = static_cast<std::size_t>(e) * R;
      std::copy(ph + a0, ph + a0 + R, fh + a0);
      std::copy(pl + a0, pl + a0 + R, fl + a0);
      for (int i = s0 + 1; i <= e; ++i) {
        const std::size_t u = static_cast<std::size_t>(i) * R;
        extreme_of(fh + u, fh + u - R, ph + u, R, true);
        extreme_of(fl + u, fl + u - R, pl + u, R, false);
      }
      std::copy(ph + e0, ph + e0 + R, bh + e0);
      std::copy(pl + e0, pl + e0 + R, bl + e0);
      for (int i = e - 1; i >= s0; --i) {
        const std::size_t u = static_cast<std::size_t>(i) * R;
        extreme_of(bh + u, bh + u + R, ph + u, R, true);
        extreme_of(bl + u, bl + u + R, pl + u, R, false);
      }
    }
  }
  // Each threshold counted once more for the image's median threshold. The
  // two drops of every level (the share of the range, the cap below the
  // background) tabulated once: 4,800 blocks of a 640x480 image take them.
  // Truncation keeps order, so the truncated smaller drop is the smaller of
  // the truncated drops: integer tables.
  std::array<int, 256> of_range, of_level;
  for (int v = 0; v < 256; ++v) {
    of_range[static_cast<std::size_t>(v)] = static_cast<int>(share * v);
    of_level[static_cast<std::size_t>(v)] = static_cast<int>(cfg.max_drop_share * v);
  }
  // Raw pointers again, for the byte stores.
  const int floor_dn = cfg.min_contrast_dn;
  std::uint8_t* const tmap = out.threshold_map.data();
  std::uint8_t* const bmap = out.background_map.data();
  const std::uint8_t* const bh = bwd_hi.data();
  const std::uint8_t* const fh = fwd_hi.data();
  const std::uint8_t* const bl = bwd_lo.data();
  const std::uint8_t* const fl = fwd_lo.data();
  for (int c = 0; c < bc; ++c) {
    // The window of block c is [c, c + win - 1] in the padded row.
    const std::size_t a = static_cast<std::size_t>(c) * R, b = static_cast<std::size_t>(c + win - 1) * R;
    for (std::size_t r = 0; r < R; ++r) {
      const int hi = std::max(bh[a + r], fh[b + r]);
      const int lo = std::min(bl[a + r], fl[b + r]);
      const int drop = std::max(floor_dn, std::min(of_range[static_cast<std::size_t>(hi - lo)], of_level[static_cast<std::size_t>(hi)]));
      const std::size_t i = r * static_cast<std::size_t>(bc) + static_cast<std::size_t>(c);
      tmap[i] = static_cast<std::uint8_t>(std::max(0, hi - drop));
      bmap[i] = static_cast<std::uint8_t>(hi);
    }
  }
  // Four histograms summed after, as in exposure_stats: neighbouring blocks
  // mostly share a threshold.
  std::array<std::array<int, 256>, 4> part{};
  const std::size_t nmap = out.threshold_map.size();
  std::size_t k = 0;
  for (; k + 4 <= nmap; k += 4) {
    for (std::size_t j = 0; j < 4; ++j) ++part[j][out.threshold_map[k + j]];
  }
  for (; k < nmap; ++k) ++part[0][out.threshold_map[k]];
  std::array<int, 256> counts{};
  for (int v = 0; v < 256; ++v) counts[static_cast<std::size_t>(v)] = part[0][v] + part[1][v] + part[2][v] + part[3][v];
  // The median: the value at position n/2 of the sorted thresholds.
  out.threshold_dn = 0;
  const std::size_t half = out.threshold_map.size() / 2;
  std::size_t seen = 0;
  for (int v = 0; v < 256 && !out.threshold_map.empty(); ++v) {
    seen += static_cast<std::size_t>(counts[static_cast<std::size_t>(v)]);
    if (seen > half) {
      out.threshold_dn = v;
      break;
    }
  }
}

}  // namespace

void scan_dark_bands(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg, BandScan& out, bool defer_splits) {
  out.points.clear();
  out.edges.clear();
  out.deferred.clear();
  out.deferred_points.clear();
  out.rows_scanned = 0;
  out.whole_points = out.split_points = 0;
  out.threshold_dn = 0;
  out.block_cols = out.block_rows = 0;
  out.threshold_map.clear();
  out.background_map.clear();
  if (img.empty() || img.type() != CV_8UC1) {
    out.exposure = ExposureVerdict::no_contrast;
    return;
  }
  const ExposureStats stats = exposure_stats(img);
  out.stats = stats;
  out.exposure = judge_exposure(stats, cfg.exposure);
  out.backdrop_dn = stats.p98;
  // An overexposed frame is scanned: a dark pipe on a deck clipped white is
  // plainer than ever (PipeLocator::locate gives the exposure as the reason
  // when it finds no pipe).
  if (out.exposure != ExposureVerdict::ok && out.exposure != ExposureVerdict::overexposed) return;
  const int W = img.cols;
  const double wmin = widths.overall_min();
  const double wmax = widths.overall_max();
  if (wmax < 0.0) return;
  // Far enough either side of the widest band to see the deck beside it.
  const int reach = static_cast<int>(std::ceil(wmax / BandScan::kBlock)) + 1;
  local_thresholds(img, reach, cfg, out);
  const int step = std::max(1, cfg.row_step);
  // Room for a few bands a row (a rack of stands gives four or five), so
  // that a fresh scan does not grow its vectors a dozen times.
  const auto rows = static_cast<std::size_t>((img.rows + step - 1) / step);
  out.points.reserve(6 * rows);
  out.edges.reserve(2 * rows);
  if (defer_splits) out.deferred.reserve(6 * rows);
  static thread_local DarkMask dark;
  for (int y = 0; y < img.rows; y += step) {
    ++out.rows_scanned;
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    const std::size_t brow = static_cast<std::size_t>(y / BandScan::kBlock) * out.block_cols;
    const std::uint8_t* thr = out.threshold_map.data() + brow;
    const std::uint8_t* bgm = out.background_map.data() + brow;
    dark.build(row, W, thr);
    int x = 0;
    int prev_b = 0;  // the end of the last run wide enough to be a band: a run widened leftwards stops there
    while (x < W) {
      x = dark.next(x, false);
      if (x >= W) break;
      int a = x;  // first dark pixel
      x = dark.next(x, true);
      // A few brighter pixels that are still well below the background (a
      // highlight, a rain streak) do not end the run.
      while (x < W) {
        const int next = dark.next(x, false);
        if (next >= W || next - x > cfg.max_gap_px) break;
        bool dark_gap = true;
        for (int k = x; k < next; ++k) dark_gap = dark_gap && row[k] + cfg.min_contrast_dn <= bgm[k >> 3];
        if (!dark_gap) break;
        x = dark.next(next, true);
      }
      int b = x;  // first bright pixel after the run
      if (cfg.own_level_threshold && b - a >= 2) {
        // The run's own threshold: the same share of the way from the deck
        // to the run's own level, not to the darkest block within reach. A
        // stand darker than the pipe beside it pulls the block threshold
        // below the lit side of a light pipe, which then is cut off (the band
        // too narrow, its centre off); the run is widened over the pixels
        // below its own threshold, up to the deck on either side. Twice: the
        // first widening takes in the lighter, lit side of a shaded pipe,
        // whose level then moves the threshold to where its edge is.
        // Brighter pixels are crossed as in the run itself (a specular stripe
        // or a rain streak: at most max_gap_px, darker than the deck by the
        // floor), but only onto the level on their near side: a step there
        // is another object, a stand seen just past the pipe's edge.
        const double bg = bgm[std::min(out.block_cols - 1, ((a + b) / 2) >> 3)];
        const int limit = static_cast<int>(wmax);
        const int a0 = a, b0 = b;
        const int lo = std::max(prev_b + 1, a0 - limit);  // the leftmost pixel the run may take
        const int hi = std::min(W, b0 + limit);           // one past the rightmost pixel the run may take
        auto mean3 = [&](int from, int dir) {  // row[from], and the next two towards dir
          int sum = 0, n = 0;
          for (int xx = from; n < 3 && xx >= 0 && xx < W; xx += dir, ++n) sum += row[xx];
          return n ? static_cast<double>(sum) / n : 0.0;
        };
        auto deck_like = [&](int k) { return row[k] + cfg.min_contrast_dn > bgm[k >> 3]; };
        for (int pass = 0; pass < kWidenPasses; ++pass) {
          const double level = static_cast<double>(sum_bytes(row, a, b)) / (b - a);
          const double t_own = bg - std::max<double>(cfg.min_contrast_dn, cfg.threshold_share * (bg - level));
          int ga = a, gb = b;  // the widened run [ga, gb)
          for (int k = a - 1; k >= lo && ga - k <= cfg.max_gap_px + 1; --k) {
            if (row[k] >= t_own) {
              // Only a pixel below the threshold within the gap's reach lets
              // the run cross: without one, stop without looking further.
              int darkest = 255;
              for (int j = k - 1; j >= std::max(lo, ga - cfg.max_gap_px - 1); --j) darkest = std::min<int>(darkest, row[j]);
              if (darkest >= t_own || deck_like(k)) break;
              continue;
            }
            if (ga - k > 1 && std::abs(mean3(k, -1) - mean3(ga, +1)) >= cfg.min_internal_step_dn) break;
            ga = k;
          }
          for (int k = b; k < hi && k - gb < cfg.max_gap_px + 1; ++k) {
            if (row[k] >= t_own) {
              int darkest = 255;
              for (int j = k + 1; j < std::min(hi, gb + cfg.max_gap_px + 1); ++j) darkest = std::min<int>(darkest, row[j]);
              if (darkest >= t_own || deck_like(k)) break;
              continue;
            }
            if (k > gb && std::abs(mean3(k, +1) - mean3(gb - 1, -1)) >= cfg.min_internal_step_dn) break;
            gb = k + 1;
          }
          if (ga == a && gb == b) break;
          a = ga;
          b = gb;
        }
        x = std::max(x, b);
      }
      const int w = b - a;
      if (w < 2 * kEdge + 2) continue;
      const bool left_in = a >= kEdge + 3;
      const bool right_in = b <= W - kEdge - 3;
      if (left_in && right_in && w + 2 < wmin) continue;
      // Narrower than any pipe could be here: not a pipe, nor one beside clutter.
      if (left_in && right_in && w + 2 < widths.local_min(a, b, y)) continue;
      prev_b = b;
      // Background beside each edge and the band's own level next to each edge.
      const double bg_l = left_in ? 0.5 * (row[a - kEdge - 1] + row[a - kEdge - 2]) : 0.0;
      const double bg_r = right_in ? 0.5 * (row[b + kEdge] + row[b + kEdge + 1]) : 0.0;
      const double in_l = 0.5 * (row[a + kEdge] + row[a + kEdge + 1]);
      const double in_r = 0.5 * (row[b - kEdge - 1] + row[b - kEdge - 2]);
      const bool left_ok = left_in && bg_l - in_l >= cfg.min_contrast_dn;
      const bool right_ok = right_in && bg_r - in_r >= cfg.min_contrast_dn;
      const float local_bg = bgm[std::min(out.block_cols - 1, ((a + b) / 2) >> 3)];
      // Each outer edge located once, when first needed.
      double el = NAN, er = NAN;
      auto left_edge = [&] {
        if (std::isnan(el)) el = left_edge_subpixel(row, a - kEdge, a + kEdge - 1, bg_l, in_l);
        return el;
      };
      auto right_edge = [&] {
        if (std::isnan(er)) er = right_edge_subpixel(row, b - kEdge, b + kEdge - 1, bg_r, in_r);
        return er;
      };
      auto push_edges = [&] {
        if (left_ok) out.edges.push_back({Vec2(left_edge(), y), +1});
        if (right_ok) out.edges.push_back({Vec2(right_edge(), y), -1});
      };
      // The run as one band: both edges against the deck, darker than it on
      // both sides across the band (not only at its edges), and of a width
      // that fits here.
      BandPoint whole;
      bool whole_fits = false;
      if (left_ok && right_ok && w - 2 <= wmax) {
        const double level = sum_bytes(row, a + kEdge, b - kEdge) / static_cast<double>(b - a - 2 * kEdge);
        left_edge();
        right_edge();
        const double width = er - el;
        const double cx = 0.5 * (el + er);
        whole = {Vec2(cx, y), width, static_cast<float>(level / (0.5 * (bg_l + bg_r))), static_cast<float>(level), local_bg};
        whole_fits = std::min(bg_l, bg_r) - level >= cfg.min_contrast_dn && widths.fits(cx, y, width);
      }
      // A run with internal steps is more than one object (the pipe before
      // or beside dark clutter), or one light pipe whose shading falls
      // steeply: the parts between the steps are the split reading. When no
      // part is a band (a highlight down a pipe, strong side light), the run
      // is judged whole only. The outer edges of a split run, and those of
      // any run that is not a band, serve the single-edge fallback of the
      // pipe locator. A run wider than three of the widest bands is a
      // horizontal structure (the monkey board): not split, a pipe before it
      // shows above and below.
      if (defer_splits && whole_fits && w <= 3.0 * wmax) {
        out.deferred.push_back({y, a, b, left_ok, right_ok, bg_l, bg_r, el, er, local_bg, out.points.size(), out.edges.size()});
        out.points.push_back(whole);
        continue;
      }
      const std::size_t before = out.points.size();
      const bool split = w <= 3.0 * wmax && split_dark_run(row, W, y, a, b, left_ok, right_ok, bg_l, bg_r, widths, cfg, out.points);
      for (std::size_t k = before; k < out.points.size(); ++k) {
        out.points[k].local_bg_dn = local_bg;
        if (whole_fits) out.points[k].reading = BandReading::split;
      }
      if (whole_fits) {
        if (split) {
          whole.reading = BandReading::whole;
          ++out.whole_points;
          out.split_points += static_cast<int>(out.points.size() - before);
        }
        out.points.push_back(whole);
      }
      if (split || !whole_fits) push_edges();
    }
  }
}

namespace {

bool resolve(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg, BandScan& scan, BandScan::DeferredRun& d) {
  if (d.split < 0) {
    d.first = scan.deferred_points.size();
    split_dark_run(img.ptr<std::uint8_t>(d.y), img.cols, d.y, d.a, d.b, d.left_ok, d.right_ok, d.bg_l, d.bg_r, widths, cfg,
                   scan.deferred_points);
    d.split = static_cast<int>(scan.deferred_points.size() - d.first);
  }
  return d.split > 0;
}

}  // namespace

bool any_deferred_split(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg, BandScan& scan) {
  for (BandScan::DeferredRun& d : scan.deferred) {
    if (resolve(img, widths, cfg, scan, d)) return true;
  }
  return false;
}

void complete_splits(const cv::Mat& img, const WidthTable& widths, const BandScanConfig& cfg, BandScan& scan) {
  if (scan.deferred.empty()) return;
  static thread_local std::vector<BandPoint> points;
  static thread_local std::vector<EdgePoint> edges;
  points.clear();
  edges.clear();
  std::size_t pi = 0, ei = 0;
  for (BandScan::DeferredRun& d : scan.deferred) {
    resolve(img, widths, cfg, scan, d);
    points.insert(points.end(), scan.points.begin() + static_cast<long>(pi), scan.points.begin() + static_cast<long>(d.point_at));
    edges.insert(edges.end(), scan.edges.begin() + static_cast<long>(ei), scan.edges.begin() + static_cast<long>(d.edge_at));
    pi = d.point_at;
    ei = d.edge_at;
    BandPoint whole = scan.points[pi++];
    if (d.split > 0) {  // as scan_dark_bands without deferring: the parts, then the whole, then the run's edges
      for (int k = 0; k < d.split; ++k) {
        BandPoint p = scan.deferred_points[d.first + static_cast<std::size_t>(k)];
        p.local_bg_dn = d.local_bg;
        p.reading = BandReading::split;
        points.push_back(p);
      }
      whole.reading = BandReading::whole;
      ++scan.whole_points;
      scan.split_points += d.split;
      if (d.left_ok) edges.push_back({Vec2(d.edge_l, d.y), +1});
      if (d.right_ok) edges.push_back({Vec2(d.edge_r, d.y), -1});
    }
    points.push_back(whole);
  }
  points.insert(points.end(), scan.points.begin() + static_cast<long>(pi), scan.points.end());
  edges.insert(edges.end(), scan.edges.begin() + static_cast<long>(ei), scan.edges.end());
  scan.points.swap(points);
  scan.edges.swap(edges);
  scan.deferred.clear();
  scan.deferred_points.clear();
}

void select_reading(const BandScan& scan, BandReading reading, BandScan& out) {
  out.exposure = scan.exposure;
  out.stats = scan.stats;
  out.threshold_dn = scan.threshold_dn;
  out.backdrop_dn = scan.backdrop_dn;
  out.rows_scanned = scan.rows_scanned;
  out.block_cols = scan.block_cols;
  out.block_rows = scan.block_rows;
  out.threshold_map = scan.threshold_map;
  out.background_map = scan.background_map;
  out.edges = scan.edges;
  out.points.clear();
  for (const BandPoint& p : scan.points) {
    if (p.reading == BandReading::both || p.reading == reading) out.points.push_back(p);
  }
  out.whole_points = reading == BandReading::whole ? scan.whole_points : 0;
  out.split_points = reading == BandReading::split ? scan.split_points : 0;
}

}  // namespace tdh::vision
