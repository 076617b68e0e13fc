#include "tdh/vision/detect_leds.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>

namespace tdh::vision {
namespace {

// A dark frame with Gaussian spots at sub-pixel centres.
cv::Mat spots(const std::vector<Vec2>& centres, double sigma = 1.6, double peak = 230.0) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(20));
  for (const Vec2& c : centres) {
    for (int y = static_cast<int>(c.y()) - 8; y <= static_cast<int>(c.y()) + 8; ++y) {
      for (int x = static_cast<int>(c.x()) - 8; x <= static_cast<int>(c.x()) + 8; ++x) {
        const double d2 = (x - c.x()) * (x - c.x()) + (y - c.y()) * (y - c.y());
        const double v = img.at<std::uint8_t>(y, x) + peak * std::exp(-d2 / (2 * sigma * sigma));
        img.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::min(255.0, v + 0.5));
      }
    }
  }
  return img;
}

TEST(DetectLeds, SubPixelCentroidsOfSymmetricSpotsAreWithinTwentiethOfAPixel) {
  const std::vector<Vec2> truth{{100.3, 50.7}, {101.1, 90.25}, {99.8, 130.5}, {100.45, 170.9}};
  const LedDetection d = detect_leds(spots(truth));
  ASSERT_EQ(d.blobs.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_LT((d.blobs[i].centre_px - truth[i]).norm(), 0.05) << i;
}

TEST(DetectLeds, ElongatedAndTinyComponentsAreRejectedByShape) {
  cv::Mat img = spots({{300.0, 200.0}});
  cv::line(img, {50, 400}, {90, 400}, cv::Scalar(250), 2);  // a reflection streak
  img.at<std::uint8_t>(10, 600) = 255;                       // a hot pixel
  const LedDetection d = detect_leds(img);
  ASSERT_EQ(d.blobs.size(), 1u);
  EXPECT_EQ(d.rejected_shape, 2);
}

TEST(DetectLeds, AnOverexposedFrameOverflowsInsteadOfYieldingBlobs) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(20));
  for (int y = 10; y < 470; y += 12) {
    for (int x = 10; x < 630; x += 12) cv::circle(img, {x, y}, 2, cv::Scalar(255), -1);
  }
  const LedDetection d = detect_leds(img);
  EXPECT_TRUE(d.overflow);
  EXPECT_TRUE(d.blobs.empty());
}

LedDetection blobs_at(const std::vector<Vec2>& c) {
  LedDetection d;
  for (const Vec2& p : c) d.blobs.push_back({p, 10, 250});
  return d;
}

TEST(MatchLeds, PairsByEpipolarBandAndBarOrderWithTheBottomLedAsIndexZero) {
  const LedDetection l = blobs_at({{400, 100}, {402, 140}, {404, 180}, {406, 220}});
  const LedDetection r = blobs_at({{210, 101}, {212, 141}, {214, 181.5}, {216, 221}});
  const LedMatch m = match_leds(l, r);
  ASSERT_TRUE(m.ok()) << to_string(m.status);
  ASSERT_EQ(m.pairs.size(), 4u);
  EXPECT_EQ(m.pairs[0].bar_index, 3);  // top of the image = highest LED
  EXPECT_EQ(m.pairs[3].bar_index, 0);
  EXPECT_DOUBLE_EQ(m.pairs[2].right_px.y(), 181.5);
}

TEST(MatchLeds, AmbiguousOrIncompleteSetsAreRejectedNotGuessed) {
  const LedDetection l = blobs_at({{400, 100}, {402, 140}, {404, 180}, {406, 220}});
  // One right LED missing.
  EXPECT_EQ(match_leds(l, blobs_at({{210, 101}, {212, 141}, {214, 181}})).status, LedMatchStatus::count_mismatch);
  // Two right candidates in one left LED's band (LEDs 3 px apart vertically).
  const LedDetection l2 = blobs_at({{400, 100}, {402, 103}, {404, 180}, {406, 220}});
  const LedDetection r2 = blobs_at({{210, 101}, {212, 102}, {214, 181}, {216, 221}});
  EXPECT_EQ(match_leds(l2, r2).status, LedMatchStatus::ambiguous);
  // Outside the epipolar band.
  EXPECT_EQ(match_leds(l, blobs_at({{210, 101}, {212, 141}, {214, 195}, {216, 221}})).status,
            LedMatchStatus::ambiguous);
  // Negative disparity is not this rig.
  EXPECT_EQ(match_leds(l, blobs_at({{600, 101}, {602, 141}, {604, 181}, {606, 221}})).status,
            LedMatchStatus::ambiguous);
  EXPECT_EQ(match_leds(LedDetection{}, l).status, LedMatchStatus::no_leds);
}

}  // namespace
}  // namespace tdh::vision
