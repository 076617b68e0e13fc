#include "tdh/vision/detect_pipe.hpp"
#include "tdh/vision/image_view.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace tdh::vision {
namespace {

// A vertical dark band between sub-pixel edges, box-filtered (exact pixel coverage).
cv::Mat band(double left_edge, double right_edge, double bg = 160.0, double dark = 35.0) {
  cv::Mat img(480, 640, CV_8UC1);
  for (int x = 0; x < 640; ++x) {
    const double cov = std::clamp(std::min(x + 0.5, right_edge) - std::max(x - 0.5, left_edge), 0.0, 1.0);
    img.col(x).setTo(cv::Scalar(std::round(bg * (1 - cov) + dark * cov)));
  }
  return img;
}

WidthTable uniform(double lo, double hi) {
  WidthTable t({640, 480}, 16);
  std::fill(t.min_px.begin(), t.min_px.end(), static_cast<float>(lo));
  std::fill(t.max_px.begin(), t.max_px.end(), static_cast<float>(hi));
  return t;
}

TEST(DetectPipe, AreaEdgesLocateABoxFilteredBandToAFewHundredthsOfAPixel) {
  for (double l : {300.0, 300.25, 300.5, 300.8}) {
    const double r = l + 27.35;
    const BandScan s = scan_dark_bands(band(l, r), uniform(20, 40));
    ASSERT_EQ(s.exposure, ExposureVerdict::ok);
    ASSERT_EQ(s.points.size(), 240u);
    EXPECT_NEAR(s.points[0].centre_px.x(), 0.5 * (l + r), 0.03) << l;
    EXPECT_NEAR(s.points[0].width_px, 27.35, 0.06) << l;
  }
}

TEST(DetectPipe, BandsOfAnotherWidthOrTouchingTheBorderAreNotPipes) {
  EXPECT_TRUE(scan_dark_bands(band(300, 312), uniform(20, 40)).points.empty());   // too narrow
  EXPECT_TRUE(scan_dark_bands(band(300, 360), uniform(20, 40)).points.empty());   // too wide
  EXPECT_TRUE(scan_dark_bands(band(-5, 25), uniform(20, 40)).points.empty());     // cut by the border
  WidthTable nowhere({640, 480}, 16);                                             // no pipe expected anywhere
  EXPECT_TRUE(scan_dark_bands(band(300, 330), nowhere).points.empty());
}

TEST(DetectPipe, RunsThatAreNotBandsKeepTheirGoodEdgesForTheStereoFallback) {
  // Too wide (a pipe merged with dark clutter): both outer edges, with the side the dark run is on.
  const BandScan wide = scan_dark_bands(band(300.4, 360.2), uniform(20, 40));
  EXPECT_TRUE(wide.points.empty());
  ASSERT_EQ(wide.edges.size(), 480u);
  EXPECT_NEAR(wide.edges[0].edge_px.x(), 300.4, 0.03);
  EXPECT_EQ(wide.edges[0].dark_side, +1);
  EXPECT_NEAR(wide.edges[1].edge_px.x(), 360.2, 0.03);
  EXPECT_EQ(wide.edges[1].dark_side, -1);
  // Cut by the left border: only the edge inside the image.
  const BandScan cut = scan_dark_bands(band(-5, 20.7), uniform(20, 40));
  EXPECT_TRUE(cut.points.empty());
  ASSERT_EQ(cut.edges.size(), 240u);
  EXPECT_NEAR(cut.edges[0].edge_px.x(), 20.7, 0.03);
  EXPECT_EQ(cut.edges[0].dark_side, -1);
  // A light run keeps its edges too: how dark it is against the deck is no reason.
  EXPECT_EQ(scan_dark_bands(band(300, 360, 160.0, 75.0), uniform(20, 40)).edges.size(), 480u);
}

// Paints a vertical band [l, r) of `level` over what the image shows (the
// nearer object last), with exact pixel coverage at its edges.
void paint(cv::Mat& img, double l, double r, double level) {
  for (int x = 0; x < img.cols; ++x) {
    const double cov = std::clamp(std::min(x + 0.5, r) - std::max(x - 0.5, l), 0.0, 1.0);
    if (cov <= 0.0) continue;
    const double v = img.at<std::uint8_t>(0, x) * (1 - cov) + level * cov;
    img.col(x).setTo(cv::Scalar(std::round(v)));
  }
}

TEST(DetectPipe, APipeBeforeDarkClutterIsTheBandBetweenTheRunsInternalSteps) {
  // The pipe (25 DN) before a wider stand (45 DN) that shows 6 px on its left
  // and 8 px on its right: one dark run, 41.4 px wide, whose pipe part
  // lies between the steps from 45 to 25 and back.
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(160));
  paint(img, 294.3, 335.7, 45.0);
  paint(img, 300.3, 327.7, 25.0);
  const BandScan s = scan_dark_bands(img, uniform(20, 40));
  ASSERT_EQ(s.points.size(), 240u);
  EXPECT_NEAR(s.points[0].centre_px.x(), 314.0, 0.05);
  EXPECT_NEAR(s.points[0].width_px, 27.4, 0.1);
  EXPECT_NEAR(s.points[0].darkness, 25.0 / 160.0, 0.01);
  // The run's outer edges stay for the single-edge fallback.
  ASSERT_EQ(s.edges.size(), 480u);
  EXPECT_NEAR(s.edges[0].edge_px.x(), 294.3, 0.05);
  EXPECT_NEAR(s.edges[1].edge_px.x(), 335.7, 0.05);
}

TEST(DetectPipe, APipeBesideClutterIsFoundWhicheverSideIsLighter) {
  // The stand's shadowed side (15 DN) against the pipe's lit side (40 DN): the
  // step up into the pipe bounds it as well as a step down would.
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(160));
  paint(img, 240.0, 290.0, 15.0);  // behind the pipe, so edge pixels mix the two
  paint(img, 280.6, 308.1, 40.0);
  const BandScan s = scan_dark_bands(img, uniform(24, 34));
  ASSERT_EQ(s.points.size(), 240u);
  EXPECT_NEAR(s.points[0].centre_px.x(), 0.5 * (280.6 + 308.1), 0.05);
  EXPECT_NEAR(s.points[0].width_px, 27.5, 0.1);
}

TEST(DetectPipe, ALightPipeWhoseShadingFallsSteeplyIsReadWholeAndSplit) {
  // A light pipe (a galvanised or worn one, lit from the left) on the deck at
  // 150: a lit plateau at 80 DN, then its shading falls steeply, 6 DN a pixel,
  // to 30 DN at its dark limb. Read whole it is 24 px wide, centred at 311.5;
  // the steep fall is also an internal step, which splits off an 18 px part
  // centred 3 px to the left, as a pipe beside a dark seam would be. Both
  // readings are kept: the stereo stage tells which one is a pipe.
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(150));
  for (int x = 300; x < 324; ++x) {
    const int level = x < 316 ? 80 : 80 - 6 * (x - 315) - (x == 323 ? 2 : 0);
    img.col(x).setTo(cv::Scalar(level));
  }
  const BandScan s = scan_dark_bands(img, uniform(16, 30));
  ASSERT_EQ(s.exposure, ExposureVerdict::ok);
  EXPECT_EQ(s.whole_points, 240);
  EXPECT_GE(s.split_points, 200);
  BandScan whole, split;
  select_reading(s, BandReading::whole, whole);
  select_reading(s, BandReading::split, split);
  ASSERT_EQ(whole.points.size(), 240u);
  EXPECT_NEAR(whole.points[0].centre_px.x(), 311.5, 0.1);
  EXPECT_NEAR(whole.points[0].width_px, 24.0, 0.2);
  ASSERT_GE(split.points.size(), 200u);
  EXPECT_LT(split.points[0].centre_px.x(), 310.0);
  EXPECT_LT(split.points[0].width_px, 20.0);
  for (const BandPoint& p : whole.points) EXPECT_NE(p.reading, BandReading::split);
  for (const BandPoint& p : split.points) EXPECT_NE(p.reading, BandReading::whole);
  // A run read one way only has no second reading.
  const BandScan plain = scan_dark_bands(band(300.3, 324.3), uniform(16, 30));
  EXPECT_EQ(plain.whole_points + plain.split_points, 0);
  BandScan one;
  select_reading(plain, BandReading::whole, one);
  EXPECT_EQ(one.points.size(), plain.points.size());
}

TEST(DetectPipe, ADeferredSplitReadingCompletesToTheScanThatSplitsAtOnce) {
  // Three runs a row: a plain band (read whole only), a light pipe whose
  // shading falls steeply (read whole and split), and a pipe before a wider
  // stand (too wide to be a band: split only). Deferred, the scan holds the
  // whole reading; completed, it is the scan that split every run at once,
  // point for point, edge for edge, in the same order.
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(150));
  paint(img, 100.3, 124.3, 35.0);
  for (int x = 300; x < 324; ++x) {
    const int level = x < 316 ? 80 : 80 - 6 * (x - 315) - (x == 323 ? 2 : 0);
    img.col(x).setTo(cv::Scalar(level));
  }
  paint(img, 474.3, 515.7, 45.0);
  paint(img, 480.3, 507.7, 25.0);
  const WidthTable widths = uniform(16, 30);
  const BandScanConfig cfg;
  const BandScan direct = scan_dark_bands(img, widths, cfg);
  ASSERT_EQ(direct.whole_points, 240);
  ASSERT_GT(direct.split_points, 0);
  BandScan deferred;
  scan_dark_bands(img, widths, cfg, deferred, /*defer_splits=*/true);
  EXPECT_EQ(deferred.deferred.size(), 480u);  // the plain band's and the light pipe's runs
  BandScan whole;
  select_reading(direct, BandReading::whole, whole);
  ASSERT_EQ(deferred.points.size(), whole.points.size());
  for (std::size_t i = 0; i < whole.points.size(); ++i) EXPECT_EQ(deferred.points[i].centre_px, whole.points[i].centre_px) << i;
  EXPECT_TRUE(any_deferred_split(img, widths, cfg, deferred));
  complete_splits(img, widths, cfg, deferred);
  EXPECT_TRUE(deferred.deferred.empty());
  EXPECT_EQ(deferred.whole_points, direct.whole_points);
  EXPECT_EQ(deferred.split_points, direct.split_points);
  ASSERT_EQ(deferred.points.size(), direct.points.size());
  for (std::size_t i = 0; i < direct.points.size(); ++i) {
    EXPECT_EQ(deferred.points[i].centre_px, direct.points[i].centre_px) << i;
    EXPECT_EQ(deferred.points[i].width_px, direct.points[i].width_px) << i;
    EXPECT_EQ(deferred.points[i].reading, direct.points[i].reading) << i;
    EXPECT_EQ(deferred.points[i].local_bg_dn, direct.points[i].local_bg_dn) << i;
  }
  ASSERT_EQ(deferred.edges.size(), direct.edges.size());
  for (std::size_t i = 0; i < direct.edges.size(); ++i) {
    EXPECT_EQ(deferred.edges[i].edge_px, direct.edges[i].edge_px) << i;
    EXPECT_EQ(deferred.edges[i].dark_side, direct.edges[i].dark_side) << i;
  }
  // A plain band alone has no split reading to find.
  BandScan plain;
  scan_dark_bands(band(300.3, 324.3), widths, cfg, plain, true);
  EXPECT_EQ(plain.deferred.size(), 240u);
  EXPECT_FALSE(any_deferred_split(band(300.3, 324.3), widths, cfg, plain));
}

TEST(DetectPipe, StepsBelowTheThresholdDoNotSplitARun) {
  // 25 against 31 DN: a change the shading of one object could make. The
  // run stays whole; too wide for a band, it leaves its two edges.
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(160));
  paint(img, 294.3, 329.7, 31.0);
  paint(img, 300.3, 327.7, 25.0);
  const BandScan s = scan_dark_bands(img, uniform(20, 34));
  EXPECT_TRUE(s.points.empty());
  EXPECT_EQ(s.edges.size(), 480u);
  // Noise alone (2 DN) never splits a band of one level.
  cv::Mat noisy = band(300.3, 327.7);
  cv::Mat noise(noisy.size(), CV_16SC1);
  cv::randn(noise, 0, 2.0);
  cv::Mat n16;
  noisy.convertTo(n16, CV_16SC1);
  cv::add(n16, noise, n16);
  n16.convertTo(noisy, CV_8UC1);
  const BandScan sn = scan_dark_bands(noisy, uniform(20, 34));
  EXPECT_EQ(sn.points.size(), 240u);
}

TEST(DetectPipe, ABandOfThePipesWidthIsABandWhateverItsShareOfTheDeck) {
  // Dark steel at 0.22 of the deck, oiled pipe at 0.44, a galvanised one at
  // 0.7: all bands with their own level; the diameter, the place and the
  // other image decide what is the pipe, never an absolute brightness.
  for (double level : {35.0, 70.0, 112.0}) {
    const BandScan s = scan_dark_bands(band(300, 327.5, 160.0, level), uniform(20, 40));
    ASSERT_EQ(s.points.size(), 240u) << level;
    EXPECT_NEAR(s.points[0].centre_px.x(), 313.75, 0.05) << level;
    EXPECT_NEAR(s.points[0].width_px, 27.5, 0.1) << level;
    EXPECT_NEAR(s.points[0].darkness, level / 160.0, 0.01) << level;
  }
  // Below the contrast floor (10 DN against 12) it is the deck's texture, not
  // a band; a dark patch elsewhere keeps the frame's own contrast up.
  cv::Mat faint = band(300, 327.5, 160.0, 150.0);
  faint.colRange(500, 600).setTo(cv::Scalar(20));
  EXPECT_TRUE(scan_dark_bands(faint, uniform(20, 40)).points.empty());
}

TEST(DetectPipe, TheThresholdFollowsTheLightAcrossTheImage) {
  // A low sun: the deck rises from 60 DN at the left to 220 DN at the right,
  // a pipe at half the deck's level on either side. One global threshold
  // cannot serve both (the left deck is darker than the right pipe).
  cv::Mat img(480, 640, CV_8UC1);
  for (int x = 0; x < 640; ++x) img.col(x).setTo(cv::Scalar(std::round(60.0 + 160.0 * x / 639.0)));
  for (const double l : {100.0, 500.0}) {
    for (int x = static_cast<int>(l); x < static_cast<int>(l) + 27; ++x) {
      img.col(x).setTo(cv::Scalar(std::round(0.5 * (60.0 + 160.0 * x / 639.0))));
    }
  }
  const BandScan s = scan_dark_bands(img, uniform(20, 40));
  ASSERT_EQ(s.points.size(), 480u);
  EXPECT_NEAR(s.points[0].centre_px.x(), 113.0, 0.3);
  EXPECT_NEAR(s.points[1].centre_px.x(), 513.0, 0.3);
  // The lower half in a hard shadow (0.4 of the light): the band is found in both halves.
  cv::Mat shadowed = band(300, 327.5, 160.0, 60.0);
  shadowed.rowRange(240, 480) *= 0.4;
  const BandScan sh = scan_dark_bands(shadowed, uniform(20, 40));
  EXPECT_GE(sh.points.size(), 236u);
  for (const BandPoint& p : sh.points) EXPECT_NEAR(p.centre_px.x(), 313.75, 0.1);
}

TEST(DetectPipe, AHighlightDownTheBandDoesNotCutItInTwo) {
  // A wet pipe: a 3 px highlight 40 DN over the band's 50 DN, on a 150 DN
  // deck; still one band between the outer edges.
  cv::Mat img = band(300.4, 327.8, 150.0, 50.0);
  img.colRange(306, 309).setTo(cv::Scalar(110));
  const BandScan s = scan_dark_bands(img, uniform(20, 40));
  ASSERT_EQ(s.points.size(), 240u);
  EXPECT_NEAR(s.points[0].centre_px.x(), 314.1, 0.05);
  EXPECT_NEAR(s.points[0].width_px, 27.4, 0.1);
}

// An image whose every row is `row` (columns from x0) on a deck of `deck`.
cv::Mat rows_of(int x0, const std::vector<int>& row, int deck) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(deck));
  for (std::size_t i = 0; i < row.size(); ++i) img.col(x0 + static_cast<int>(i)).setTo(cv::Scalar(row[i]));
  return img;
}

TEST(DetectPipe, AStripeOnTheLitSideOfAShadedPipeDoesNotCutThatSideOff) {
  // A light pipe (a rainy storm: 125 DN deck) lit from the left: 28 px from
  // x = 104 to 131, 59-76 DN on its lit half with a 2 px specular stripe at
  // 84 DN, shading to 34 DN at its dark limb; a dark stand (20 DN) 8 px to
  // its right pulls the block threshold down to the dark limb. Its own level
  // from the dark limb alone stopped the run at the stripe, too narrow to be
  // a band (no point at all); taken again once the lit side is in, with the
  // stripe crossed, it puts the edges at the pipe's.
  const std::vector<int> pipe = {76, 66, 62, 65, 59, 68, 73, 67, 73, 84, 84, 69, 65, 61,
                                 61, 58, 50, 58, 56, 52, 50, 47, 47, 38, 36, 37, 34, 40};
  cv::Mat img = rows_of(104, pipe, 125);
  img.colRange(140, 200).setTo(cv::Scalar(20));  // the stand, too wide to be a pipe
  const BandScan s = scan_dark_bands(img, uniform(20, 36));
  ASSERT_EQ(s.points.size(), 240u);
  EXPECT_NEAR(s.points[0].centre_px.x(), 118.0, 0.6);
  EXPECT_NEAR(s.points[0].width_px, 28.0, 1.0);
}

TEST(DetectPipe, AStandSeenJustPastThePipesEdgeIsNotTakenIn) {
  // A drill pipe (143 DN deck) from x = 391 to 431, 47-70 DN, darkest at its
  // right limb (40 DN), a dark stand (20 DN) 9 px to its left; past its right
  // edge a lighter stand behind it shows for 10 px: 3 px at 91-93 DN, then
  // 61-81 DN. Those last are below the run's own threshold once the pipe's
  // lit middle is in, but a step of some 35 DN separates them from the limb:
  // another object, left out of the band.
  const std::vector<int> pipe = {47, 53, 56, 59, 60, 57, 61, 64, 65, 67, 68, 65, 68, 69,
                                 70, 70, 70, 69, 72, 72, 69, 73, 64, 65, 66, 65, 66, 65,
                                 61, 68, 59, 62, 59, 54, 53, 55, 51, 49, 45, 40, 40};
  const std::vector<int> stand = {91, 93, 91, 80, 80, 77, 68, 61, 81, 81};
  std::vector<int> row = pipe;
  row.insert(row.end(), stand.begin(), stand.end());
  cv::Mat img = rows_of(391, row, 143);
  img.colRange(320, 382).setTo(cv::Scalar(20));  // too wide to be a pipe
  img.colRange(462, 530).setTo(cv::Scalar(20));  // a second one, which keeps the block threshold low there
  const BandScan s = scan_dark_bands(img, uniform(30, 50));
  ASSERT_EQ(s.points.size(), 240u);
  // One band between the pipe's edges (390.5 and 431.5), read whole: no run
  // through the stand, whose far edge (441) would be a run's outer edge.
  EXPECT_NEAR(s.points[0].centre_px.x(), 411.0, 0.2);
  EXPECT_NEAR(s.points[0].width_px, 41.0, 0.3);
  for (const EdgePoint& e : s.edges) EXPECT_GT(std::abs(e.edge_px.x() - 441.0), 5.0);
}

TEST(DetectPipe, BandsAreFoundAtEveryColumnOffsetOfTheSixteenPixelSkip) {
  // The scan skips backdrop 16 pixels at a time: a band starting anywhere in
  // such a chunk, or close after another band, is still found exactly.
  for (int start = 100; start < 132; ++start) {
    cv::Mat img = band(start + 0.3, start + 26.6);
    img.colRange(start + 40, start + 66).setTo(cv::Scalar(35));  // a second band 14 px after the first
    const BandScan s = scan_dark_bands(img, uniform(20, 40));
    ASSERT_EQ(s.points.size(), 480u) << start;
    EXPECT_NEAR(s.points[0].centre_px.x(), start + 0.3 + 13.15, 0.05) << start;
    EXPECT_NEAR(s.points[1].centre_px.x(), start + 40 + 12.5, 0.05) << start;
  }
}

TEST(DetectPipe, BandsInTheLastPartialChunkOfAnImageOfAnyWidthAreFound) {
  // The block means and the row's dark mask take sixteen pixels at a time
  // and the rest one by one: a width that is no multiple of 16 (or of the
  // 8-pixel block) leaves a tail, and a band in or across it is still found
  // exactly, with the same centre as anywhere else.
  for (const int W : {637, 641, 650, 655}) {
    WidthTable t({W, 480}, 16);
    std::fill(t.min_px.begin(), t.min_px.end(), 20.0f);
    std::fill(t.max_px.begin(), t.max_px.end(), 40.0f);
    for (int start = W - 60; start < W - 32; start += 3) {
      const double l = start + 0.3, r = start + 26.6;
      cv::Mat img(480, W, CV_8UC1);
      for (int x = 0; x < W; ++x) {
        const double cov = std::clamp(std::min(x + 0.5, r) - std::max(x - 0.5, l), 0.0, 1.0);
        img.col(x).setTo(cv::Scalar(std::round(160.0 * (1 - cov) + 35.0 * cov)));
      }
      const BandScan s = scan_dark_bands(img, t);
      ASSERT_EQ(s.exposure, ExposureVerdict::ok) << W << " " << start;
      ASSERT_EQ(s.points.size(), 240u) << W << " " << start;
      EXPECT_NEAR(s.points[0].centre_px.x(), 0.5 * (l + r), 0.05) << W << " " << start;
      EXPECT_NEAR(s.points[239].width_px, r - l, 0.08) << W << " " << start;
    }
  }
}

// The block maps against their definition, on images whose sides are not
// multiples of the 8-px block or the 16-px step: block means over every
// fourth row (integer means), then per block row the brightest (background)
// and darkest mean within reach, and the threshold the configured share of
// the way down, at least the contrast floor below the background.
TEST(DetectPipe, TheBlockMapsFollowTheirDefinitionOnImagesOfAnySize) {
  std::mt19937 gen(7);
  std::uniform_int_distribution<int> px(20, 230);
  for (const auto& [w, h] : {std::pair{640, 480}, std::pair{637, 477}, std::pair{653, 485}}) {
    cv::Mat img(h, w, CV_8UC1);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) img.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(px(gen));
    for (double drop_share : {1.0, 0.15}) {
      BandScanConfig cfg;
      cfg.max_drop_share = drop_share;
      WidthTable widths({w, h}, 16);
      std::fill(widths.min_px.begin(), widths.min_px.end(), 20.0f);
      std::fill(widths.max_px.begin(), widths.max_px.end(), 40.0f);
      const BandScan s = scan_dark_bands(img, widths, cfg);
      const int bc = (w + 7) / 8, br = (h + 7) / 8, reach = 6;  // ceil(40 / 8) + 1
      ASSERT_EQ(s.block_cols, bc);
      ASSERT_EQ(s.block_rows, br);
      std::vector<int> mean(static_cast<std::size_t>(bc * br));
      for (int r = 0; r < br; ++r)
        for (int c = 0; c < bc; ++c) {
          int sum = 0, n = 0;
          for (int y = 8 * r; y < std::min(h, 8 * r + 8); y += 4)
            for (int x = 8 * c; x < std::min(w, 8 * c + 8); ++x, ++n) sum += img.at<std::uint8_t>(y, x);
          mean[static_cast<std::size_t>(r * bc + c)] = sum / n;
        }
      for (int r = 0; r < br; ++r)
        for (int c = 0; c < bc; ++c) {
          int hi = 0, lo = 255;
          for (int k = std::max(0, c - reach); k <= std::min(bc - 1, c + reach); ++k) {
            hi = std::max(hi, mean[static_cast<std::size_t>(r * bc + k)]);
            lo = std::min(lo, mean[static_cast<std::size_t>(r * bc + k)]);
          }
          const int drop = std::max(cfg.min_contrast_dn, std::min(static_cast<int>(cfg.threshold_share * (hi - lo)),
                                                                  static_cast<int>(drop_share * hi)));
          const std::size_t i = static_cast<std::size_t>(r * bc + c);
          ASSERT_EQ(s.background_map[i], hi) << w << "x" << h << " block " << c << "," << r;
          ASSERT_EQ(s.threshold_map[i], std::max(0, hi - drop)) << w << "x" << h << " block " << c << "," << r;
        }
    }
  }
}

TEST(DetectPipe, OverexposedBlackAndFlatFramesAreJudgedBeforeScanning) {
  EXPECT_EQ(scan_dark_bands(cv::Mat(480, 640, CV_8UC1, cv::Scalar(255)), uniform(20, 40)).exposure,
            ExposureVerdict::overexposed);
  EXPECT_EQ(scan_dark_bands(cv::Mat(480, 640, CV_8UC1, cv::Scalar(2)), uniform(20, 40)).exposure,
            ExposureVerdict::too_dark);
  EXPECT_EQ(scan_dark_bands(cv::Mat(480, 640, CV_8UC1, cv::Scalar(120)), uniform(20, 40)).exposure,
            ExposureVerdict::no_contrast);
}

TEST(ImageView, ColourAnd16BitAreConvertedWrongSizeAndTypeRefused) {
  const ImageSize size{640, 480};
  EXPECT_TRUE(to_mono8(cv::Mat(480, 640, CV_8UC3, cv::Scalar(10, 20, 30)), size).converted);
  const MonoImage m16 = to_mono8(cv::Mat(480, 640, CV_16UC1, cv::Scalar(65535)), size);
  ASSERT_TRUE(m16.ok());
  EXPECT_EQ(m16.gray.at<std::uint8_t>(0, 0), 255);
  EXPECT_EQ(to_mono8(cv::Mat(240, 320, CV_8UC1), size).status, ImageStatus::wrong_size);
  EXPECT_EQ(to_mono8(cv::Mat(480, 640, CV_32FC1), size).status, ImageStatus::unsupported_type);
  EXPECT_EQ(to_mono8(cv::Mat(), size).status, ImageStatus::empty);
}

}  // namespace
}  // namespace tdh::vision
