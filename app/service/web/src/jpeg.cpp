#include "tdh/web/jpeg.hpp"

#include <turbojpeg.h>

#include <memory>

namespace tdh::web {

namespace {

struct Compressor {
  tjhandle h = tjInitCompress();
  ~Compressor() {
    if (h) tjDestroy(h);
  }
};

}  // namespace

std::string encode_gray_jpeg(const cv::Mat& gray, int quality) {
  if (gray.empty() || gray.type() != CV_8UC1) return {};
  thread_local Compressor c;
  if (!c.h) return {};
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  if (tjCompress2(c.h, gray.data, gray.cols, static_cast<int>(gray.step[0]), gray.rows, TJPF_GRAY, &buf, &size,
                  TJSAMP_GRAY, quality, TJFLAG_FASTDCT) != 0) {
    if (buf) tjFree(buf);
    return {};
  }
  std::string out(reinterpret_cast<const char*>(buf), size);
  tjFree(buf);
  return out;
}

}  // namespace tdh::web
