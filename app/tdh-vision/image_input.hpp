#pragma once
// Reading the images of the offline subcommands (locate, leds): a message
// that names the file and says what was expected, for every way a file can
// be wrong (missing, empty, truncated, not an image, a size other than the
// model's, or a header declaring more pixels than the decoder will take),
// never OpenCV's own assertion text.
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <fstream>
#include <optional>
#include <string>

namespace tdh::app {

// The width and height a PNG file's header declares (IHDR), without decoding
// it; nullopt for a file that is not a PNG or too short to say.
inline std::optional<std::array<std::uint32_t, 2>> png_declared_size(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  unsigned char h[24];
  if (!f.read(reinterpret_cast<char*>(h), sizeof h)) return std::nullopt;
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  for (int i = 0; i < 8; ++i) {
    if (h[i] != sig[i]) return std::nullopt;
  }
  if (h[12] != 'I' || h[13] != 'H' || h[14] != 'D' || h[15] != 'R') return std::nullopt;
  auto be32 = [&](int at) {
    return (std::uint32_t{h[at]} << 24) | (std::uint32_t{h[at + 1]} << 16) | (std::uint32_t{h[at + 2]} << 8) | h[at + 3];
  };
  return std::array<std::uint32_t, 2>{be32(16), be32(20)};
}

// True when the file starts with the PNG signature.
inline bool starts_as_png(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  unsigned char h[8];
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  return f.read(reinterpret_cast<char*>(h), sizeof h) && std::equal(h, h + 8, sig);
}

// Reads `path` (which = "left" / "right") into `out`. Only PNG files are
// decoded: OpenCV picks a decoder by the content, and some of its decoders
// abort the process on a bad file (GDCM asserts on a truncated DICOM header,
// which a file with "DICM" at byte 128 reaches; the png_locate fuzz target
// found it). With an expected size, a PNG declaring another size is refused
// before it is decoded. Returns an empty string on success, else the message.
inline std::string read_image(const std::string& path, const char* which, const std::optional<cv::Size>& expected,
                              cv::Mat& out) {
  auto size_text = [](long w, long h) { return std::to_string(w) + "x" + std::to_string(h) + " px"; };
  {
    std::ifstream probe(path, std::ios::binary);
    if (probe && probe.peek() != std::ifstream::traits_type::eof() && !starts_as_png(path)) {
      return std::string(which) + " image " + path + " is not a PNG file (the images are read as PNG only)";
    }
  }
  const std::string expect = expected ? ", the model is calibrated for " + size_text(expected->width, expected->height) : "";
  if (const auto d = png_declared_size(path)) {
    const bool differs = expected && (static_cast<long>((*d)[0]) != expected->width || static_cast<long>((*d)[1]) != expected->height);
    // OpenCV refuses images of more than 2^30 pixels (CV_IO_MAX_IMAGE_PIXELS).
    const bool huge = static_cast<double>((*d)[0]) * (*d)[1] > static_cast<double>(1 << 30);
    if (differs || huge) {
      return std::string(which) + " image " + path + " is " + size_text((*d)[0], (*d)[1]) +
             (expected ? expect : ", more than the decoder reads (2^30 pixels)");
    }
  }
  try {
    out = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    out.release();
  }
  if (out.empty()) return std::string("cannot read ") + which + " image " + path + " (missing, truncated or not an image)";
  if (expected && (out.cols != expected->width || out.rows != expected->height)) {
    return std::string(which) + " image " + path + " is " + size_text(out.cols, out.rows) + expect;
  }
  return {};
}

}  // namespace tdh::app
