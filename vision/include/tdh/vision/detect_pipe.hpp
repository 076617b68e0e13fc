#pragma once
// 2-D pipe detection in one image: the dark band of the expected width
// (DESIGN.md section 1, step 1; thesis 1.2.4: "the pipe appear[s] with lower
// intensity and different width compared to the other objects"). Every cue is
// relative: a row is scanned for runs darker than a threshold set by what
// surrounds each place (between the brightest and the darkest 8x8 block
// means within reach of the widest band), so the deck's texture, a
// shadow, a gradient, a floodlight or the exposure move the threshold with
// them. A run whose width fits the window expected at that image position
// (from the calibrated model and the plausible depth range, see WidthTable)
// and that is darker than the image beside it on both sides by the contrast
// floor gives one centre point with sub-pixel edges. How dark it is against
// the deck is never a reason to drop it: a light pipe on a light deck is a
// pipe; clutter is told apart by its diameter, its place and the other image.
#include "tdh/vision/frames.hpp"
#include "tdh/vision/image_view.hpp"

#include <opencv2/core.hpp>

#include <algorithm>
#include <cstdint>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace tdh::vision {

// Expected band width, in px, per image region: min_px > max_px means no
// pipe can appear there. Built by the pipe locator from the model.
struct WidthTable {
  int bin_px = 16;
  int bin_shift = 4;  // log2(bin_px) when it is a power of two, else -1
  int cols = 0;
  int rows = 0;
  std::vector<float> min_px;
  std::vector<float> max_px;

  WidthTable() = default;
  WidthTable(const ImageSize& image, int bin);
  std::size_t index(double x, double y) const;
  bool fits(double x, double y, double width_px) const {
    const std::size_t i = index(x, y);
    return width_px >= min_px[i] && width_px <= max_px[i];
  }
  // Smallest and largest width anywhere (for the scan's cheap first test).
  float overall_min() const;
  // Smallest width of a band centred anywhere in [x0, x1] on row y (1e9 when
  // no pipe can appear there).
  float local_min(int x0, int x1, int y) const;
  float overall_max() const;

 private:
  int bin_of(int v) const;
};

struct BandScanConfig {
  int row_step = 2;          // rows scanned: 0, step, 2 step, ...
  // Background minus band level, on both sides: the contrast floor, about
  // six times the noise of the 2-pixel means it is measured on at 2 DN.
  int min_contrast_dn = 12;
  // Where the local threshold lies between the brightest block mean within
  // reach (the deck beside a band, 0) and the darkest (the band itself, 1).
  // Nearer the band than half way: a highlight or a patch down the pipe
  // stays below it, and the deck's own texture above it.
  double threshold_share = 0.7;
  // ...and at most this share of the background below it (1: no cap). A
  // cap keeps a light pipe beside a dark stand under the threshold, but lets
  // the deck's texture in: 0.15 lost 8 of the default world's 500 poses and
  // found no more light pipes in the field scenarios, so it is off.
  double max_drop_share = 1.0;
  // A run broken by at most this many brighter pixels that are still darker
  // than the background by the floor (a highlight down a wet pipe, a rain
  // streak) is one run.
  int max_gap_px = 4;
  // A dark run that is not one band (the pipe in front of, or beside, dark
  // clutter) is split at its internal steps: a change of at least this many
  // DN between the 3-pixel means either side of a point. Shading inside one
  // object changes by 1-2 DN per pixel; the noise of a 3-pixel mean is about
  // 1.2 DN at the default 2 DN.
  int min_internal_step_dn = 10;
  // Each run is widened over the pixels below its own threshold: the
  // threshold_share of the way from the deck to the run's own level. The
  // block thresholds find the run; its own level sets its extent, so a dark
  // stand within reach no longer cuts off the lit side of a lighter pipe.
  bool own_level_threshold = true;
  ExposureLimits exposure;
};

// Which reading of its dark run a band point belongs to. A run with both
// edges against the deck and of a width that fits is one band read whole;
// if it also has internal steps, the parts between them are a second
// reading: the same run may be a light pipe whose shading falls steeply
// towards its dark side (whole), or a pipe beside a dark seam, bar or stand
// (split). The scan cannot tell the two apart; the stereo stage can (the
// same diameter in both images), so the pipe locator tries the whole
// reading and then the split one. Runs with one reading only are `both`.
enum class BandReading : std::uint8_t { both, whole, split };

struct BandPoint {
  Vec2 centre_px;         // midpoint of the two sub-pixel edges, observed pixels
  double width_px = 0.0;  // distance between the edges
  float darkness = 0.0f;  // mean level across the band / background beside it
  float level_dn = 0.0f;  // mean level across the band
  float local_bg_dn = 0.0f;  // the brightest block mean within reach: the deck around the band
  BandReading reading = BandReading::both;
};

// One sub-pixel edge of a dark run that is not a band (wider than a pipe,
// without contrast on its other side, or cut by the border): the pipe
// locator pairs these with a band in the other image.
struct EdgePoint {
  Vec2 edge_px;        // observed pixels
  int dark_side = +1;  // +1: the run lies right of the edge (a left edge); -1: left of it
};

struct BandScan {
  ExposureVerdict exposure = ExposureVerdict::ok;
  ExposureStats stats;
  int threshold_dn = 0;  // the median of the local thresholds (for logs)
  int backdrop_dn = 0;   // the image's bright end (98th percentile)
  int rows_scanned = 0;
  // The local thresholds, one per 8x8 block (block_cols per block row).
  static constexpr int kBlock = 8;
  int block_cols = 0, block_rows = 0;
  std::vector<std::uint8_t> threshold_map;
  std::vector<std::uint8_t> background_map;  // the brightest block mean within reach
  std::size_t block_at(double x, double y) const {
    const int c = std::clamp(static_cast<int>(x) / kBlock, 0, block_cols - 1);
    const int r = std::clamp(static_cast<int>(y) / kBlock, 0, block_rows - 1);
    return static_cast<std::size_t>(r) * block_cols + c;
  }
  int threshold_at(double x, double y) const { return threshold_map[block_at(x, y)]; }
  int background_at(double x, double y) const { return background_map[block_at(x, y)]; }
  std::vector<BandPoint> points;  // every band of a plausible width, row by row (both readings)
  std::vector<EdgePoint> edges;   // the good edges of dark runs that are not bands
  int whole_points = 0, split_points = 0;  // points of runs read two ways (BandReading)
  // Runs read whole whose split reading is not taken yet (scan_dark_bands
  // with defer_splits): their whole points are in `points` (as `both`), their
  // split points and edges are not. The pipe locator tries the whole reading
  // first, and most frames give the pipe there: splitting every run that is
  // already a band cost 13 % of a default-world pair. resolve_deferred and
  // complete_splits take the rest when it is needed.
  struct DeferredRun {
    int y = 0, a = 0, b = 0;
    bool left_ok = false, right_ok = false;
    double bg_l = 0.0, bg_r = 0.0, edge_l = 0.0, edge_r = 0.0;
    float local_bg = 0.0f;
    std::size_t point_at = 0, edge_at = 0;  // where its whole point is, and where its edges go
    int split = -1;                         // -1: not tried yet; else its split points' count
    std::size_t first = 0;                  // ...from here in deferred_points
  };
  std::vector<DeferredRun> deferred;
  std::vector<BandPoint> deferred_points;
};

// The scan with the points of one reading: those of `reading` and those
// read one way only (`both`). For the pipe locator.
void select_reading(const BandScan& scan, BandReading reading, BandScan& out);

// Reusable output storage keeps a detection loop free of allocations.
BandScan scan_dark_bands(const cv::Mat& mono8, const WidthTable& widths, const BandScanConfig& cfg = {});
void scan_dark_bands(const cv::Mat& mono8, const WidthTable& widths, const BandScanConfig& cfg, BandScan& out,
                     bool defer_splits = false);

// For a scan with deferred splits (same image, widths and configuration):
// whether any run read whole also has a split reading, trying the runs in
// order until one has (so that a frame read two ways is known early); and
// the whole scan, every split taken, as scan_dark_bands without deferring
// gives it (points, edges and counts, in the same order).
bool any_deferred_split(const cv::Mat& mono8, const WidthTable& widths, const BandScanConfig& cfg, BandScan& scan);
void complete_splits(const cv::Mat& mono8, const WidthTable& widths, const BandScanConfig& cfg, BandScan& scan);

// The bands inside one dark run [a, b) of a row that is not itself a band:
// the parts between its internal steps (and its outer edges when they have
// contrast) whose width fits and that are darker than the background beside
// the run by the contrast floor. Appends to `out` and returns whether it found
// any (false: one object, or no part is a band); for scan_dark_bands and tests.
bool split_dark_run(const std::uint8_t* row, int row_width, int y, int a, int b, bool left_ok, bool right_ok, double bg_l, double bg_r,
                    const WidthTable& widths, const BandScanConfig& cfg, std::vector<BandPoint>& out);

// Sub-pixel edge of a dark run by the area of its edge profile: over a window
// [x0, x1] the covered fraction of each pixel is (bg - v) / (bg - dark), and
// the summed coverage is the distance from the edge to the window's end. Exact
// for a box-filtered step, insensitive to where the threshold sits. Inline:
// the band scan asks for two or more per dark run.
inline double edge_coverage(const std::uint8_t* row, int x0, int x1, double bg, double dark) {
  const double inv = 1.0 / (bg - dark);
  double covered = 0.0;
#if defined(__SSE2__)
  // std::min(std::max(c, 0.0), 1.0), NaN kept, as MAXSD and MINSD: std::max
  // compiles to a branch here, and whether a pixel beside the edge is
  // brighter than the deck's level is a coin toss on every new frame (the
  // scan's most mispredicted branch). MAXSD(0, c) is c unless 0 > c, and c
  // when c is NaN; MINSD(1, c) likewise: the same values as the std:: pair.
  const __m128d zero = _mm_setzero_pd(), one = _mm_set_sd(1.0);
  for (int x = x0; x <= x1; ++x) {
    const __m128d c = _mm_set_sd((bg - row[x]) * inv);
    covered += _mm_cvtsd_f64(_mm_min_sd(one, _mm_max_sd(zero, c)));
  }
#else
  for (int x = x0; x <= x1; ++x) covered += std::min(std::max((bg - row[x]) * inv, 0.0), 1.0);
#endif
  return covered;
}
inline double left_edge_subpixel(const std::uint8_t* row, int x0, int x1, double bg, double dark) {
  return x1 + 0.5 - edge_coverage(row, x0, x1, bg, dark);
}
inline double right_edge_subpixel(const std::uint8_t* row, int x0, int x1, double bg, double dark) {
  return x0 - 0.5 + edge_coverage(row, x0, x1, bg, dark);
}

}  // namespace tdh::vision
