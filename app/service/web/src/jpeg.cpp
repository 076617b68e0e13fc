#include "tdh/web/jpeg.hpp"

#include <turbojpeg.h>

#include <memory>

namespace tdh::web {

namespace {

// The thread's compressor and its output buffer, kept from one image to the
// next: a buffer allocated per image (the largest JPEG an image can make,
// 0.6 MB for a frame pair) is a fresh mapping each time, faulted in page by
// page and unmapped after, and unmapping interrupts every core the process
// runs on, the loop's too.
struct Compressor {
  tjhandle h = tjInitCompress();
  unsigned char* buf = nullptr;
  unsigned long capacity = 0;
  ~Compressor() {
    if (buf) tjFree(buf);
    if (h) tjDestroy(h);
  }
};

}  // namespace

std::string encode_gray_jpeg(const cv::Mat& gray, int quality) {
  if (gray.empty() || gray.type() != CV_8UC1) return {};
  thread_local Compressor c;
  if (!c.h) return {};
  const unsigned long need = tjBufSize(gray.cols, gray.rows, TJSAMP_GRAY);
  if (need == static_cast<unsigned long>(-1)) return {};
  if (c.capacity < need) {
    if (c.buf) tjFree(c.buf);
    c.buf = tjAlloc(static_cast<int>(need));
    c.capacity = c.buf ? need : 0;
    if (!c.buf) return {};
  }
  unsigned long size = c.capacity;
  if (tjCompress2(c.h, gray.data, gray.cols, static_cast<int>(gray.step[0]), gray.rows, TJPF_GRAY, &c.buf, &size,
                  TJSAMP_GRAY, quality, TJFLAG_FASTDCT | TJFLAG_NOREALLOC) != 0)
    return {};
  return std::string(reinterpret_cast<const char*>(c.buf), size);
}

}  // namespace tdh::web
