#pragma once
// Checking and normalising camera images before detection. Detection works on
// 8-bit single-channel images of the calibrated size; anything else is either
// converted (colour, 16-bit) or refused with a reason, never guessed at.
#include "tdh/vision/camera_model.hpp"

#include <opencv2/core.hpp>

#include <cstdint>

namespace tdh::vision {

enum class ImageStatus : std::uint8_t {
  ok = 0,
  empty,             // no pixels
  wrong_size,        // not the calibrated width x height
  unsupported_type,  // neither 8/16-bit mono nor 8-bit BGR/BGRA
};
const char* to_string(ImageStatus s);

struct MonoImage {
  ImageStatus status = ImageStatus::empty;
  cv::Mat gray;  // CV_8UC1, expected size; shares the input's buffer when no conversion was needed
  bool converted = false;
  bool ok() const { return status == ImageStatus::ok; }
};

// Converts BGR/BGRA (8-bit) and 16-bit mono to 8-bit mono; refuses empty
// images, other types and any size other than `expected`.
MonoImage to_mono8(const cv::Mat& image, const ImageSize& expected);

// Exposure figures from a sparse grid of pixels (every 4th row and column):
// enough to tell an overexposed or black frame from a usable one in
// microseconds.
struct ExposureStats {
  int p02 = 0;              // 2nd percentile, DN
  int median = 0;           // DN
  int p98 = 0;              // 98th percentile, DN
  double saturated = 0.0;   // fraction of samples >= 250 DN
};
ExposureStats exposure_stats(const cv::Mat& mono8);

enum class ExposureVerdict : std::uint8_t { ok = 0, overexposed, too_dark, no_contrast };
const char* to_string(ExposureVerdict v);

struct ExposureLimits {
  double max_saturated = 0.30;  // more saturated samples than this: overexposed
  int min_median = 12;          // below: the camera is black (cap on, dead sensor, no light)
  int min_contrast = 30;        // p98 - p02 below this: nothing to see
};
ExposureVerdict judge_exposure(const ExposureStats& s, const ExposureLimits& lim = {});

// What a camera driver's exposure control needs to know (published to the
// PLC): over when more than 2 % of the samples are saturated (the highlights
// are clipped), under when the bright end stays below a quarter of the range
// (the image uses too few grey levels), else ok.
enum class ExposureState : std::uint8_t { ok = 0, under = 1, over = 2 };
const char* to_string(ExposureState s);
ExposureState exposure_state(const ExposureStats& s);

}  // namespace tdh::vision
