// An image file into `tdh-vision locate`: decoded as the command decodes it
// (cv::imdecode, IMREAD_UNCHANGED, so 16-bit, colour and alpha images
// arrive as they are), then the pipe locator on it as the left and the right
// image, with the default world's true model (fuzz/data/model.yaml). A bad
// image is a PipeStatus::bad_image with a reason, never a crash.
#include "fuzz_common.hpp"
#include "tdh/config/model_file.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <opencv2/imgcodecs.hpp>

#include <cstdlib>
#include <vector>

using namespace tdh;

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // A header may claim any size: keep decoding within what a camera gives
  // (4 Mpixel), as a fuzzer has no use for gigabyte allocations.
  ::setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "4194304", 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const vision::PipeLocator locator(config::load_model(fuzz::source_file("fuzz/data/model.yaml")));
  if (size == 0) return 0;
  const cv::Mat buf(1, static_cast<int>(size), CV_8U, const_cast<std::uint8_t*>(data));
  cv::Mat img;
  try {
    img = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    return 0;  // the decoder's own refusal: locate is never reached, as in the command
  }
  if (img.empty()) return 0;
  const vision::PipeResult r = locator.locate(img, img, 0.0, 0.0);
  if (r.status == vision::PipeStatus::bad_image && r.reason.empty()) fuzz::violated("bad_image without a reason");
  return 0;
}
