#include "tdh/vision/image_view.hpp"

#include <opencv2/imgproc.hpp>

#include <array>

namespace tdh::vision {

const char* to_string(ImageStatus s) {
  switch (s) {
    case ImageStatus::ok: return "ok";
    case ImageStatus::empty: return "empty image";
    case ImageStatus::wrong_size: return "image size differs from the calibrated size";
    case ImageStatus::unsupported_type: return "unsupported pixel type (need 8/16-bit mono or 8-bit BGR/BGRA)";
  }
  return "unknown";
}

const char* to_string(ExposureVerdict v) {
  switch (v) {
    case ExposureVerdict::ok: return "ok";
    case ExposureVerdict::overexposed: return "overexposed frame";
    case ExposureVerdict::too_dark: return "camera image is black";
    case ExposureVerdict::no_contrast: return "image has no contrast";
  }
  return "unknown";
}

const char* to_string(ExposureState s) {
  switch (s) {
    case ExposureState::ok: return "ok";
    case ExposureState::under: return "under";
    case ExposureState::over: return "over";
  }
  return "unknown";
}

ExposureState exposure_state(const ExposureStats& s) {
  if (s.saturated > 0.02) return ExposureState::over;
  if (s.p98 < 64) return ExposureState::under;
  return ExposureState::ok;
}

MonoImage to_mono8(const cv::Mat& image, const ImageSize& expected) {
  MonoImage out;
  if (image.empty()) return out;
  if (image.cols != expected.width || image.rows != expected.height) {
    out.status = ImageStatus::wrong_size;
    return out;
  }
  switch (image.type()) {
    case CV_8UC1:
      out.gray = image;
      break;
    case CV_8UC3:
      cv::cvtColor(image, out.gray, cv::COLOR_BGR2GRAY);
      out.converted = true;
      break;
    case CV_8UC4:
      cv::cvtColor(image, out.gray, cv::COLOR_BGRA2GRAY);
      out.converted = true;
      break;
    case CV_16UC1:
      image.convertTo(out.gray, CV_8U, 1.0 / 257.0);
      out.converted = true;
      break;
    default:
      out.status = ImageStatus::unsupported_type;
      return out;
  }
  out.status = ImageStatus::ok;
  return out;
}

ExposureStats exposure_stats(const cv::Mat& img) {
  // Four histograms, one per sample of a group of four, summed after: on a
  // deck of one grey the samples fall into few bins, and one histogram would
  // make each increment wait for the one before.
  std::array<std::array<int, 256>, 4> part{};
  int n = 0;
  for (int y = 0; y < img.rows; y += 4) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(y);
    int x = 0;
    for (; x + 12 < img.cols; x += 16) {
      ++part[0][row[x]];
      ++part[1][row[x + 4]];
      ++part[2][row[x + 8]];
      ++part[3][row[x + 12]];
    }
    for (; x < img.cols; x += 4) ++part[0][row[x]];
    n += (img.cols + 3) / 4;
  }
  std::array<int, 256> hist{};
  for (int v = 0; v < 256; ++v) hist[v] = part[0][v] + part[1][v] + part[2][v] + part[3][v];
  ExposureStats s;
  if (n == 0) return s;
  auto percentile = [&](double q) {
    const int target = static_cast<int>(q * n);
    int acc = 0;
    for (int v = 0; v < 256; ++v) {
      acc += hist[v];
      if (acc > target) return v;
    }
    return 255;
  };
  s.p02 = percentile(0.02);
  s.median = percentile(0.5);
  s.p98 = percentile(0.98);
  int sat = 0;
  for (int v = 250; v < 256; ++v) sat += hist[v];
  s.saturated = static_cast<double>(sat) / n;
  return s;
}

ExposureVerdict judge_exposure(const ExposureStats& s, const ExposureLimits& lim) {
  if (s.saturated > lim.max_saturated) return ExposureVerdict::overexposed;
  if (s.median < lim.min_median && s.p98 < lim.min_median + lim.min_contrast) return ExposureVerdict::too_dark;
  if (s.p98 - s.p02 < lim.min_contrast) return ExposureVerdict::no_contrast;
  return ExposureVerdict::ok;
}

}  // namespace tdh::vision
