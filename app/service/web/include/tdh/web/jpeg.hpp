#pragma once
// Baseline JPEG of an 8-bit mono image with libturbojpeg (the browser's
// live view); one compressor per thread.
#include <opencv2/core.hpp>

#include <string>

namespace tdh::web {

// Empty string when the image is empty or not 8-bit mono.
std::string encode_gray_jpeg(const cv::Mat& gray, int quality);

}  // namespace tdh::web
