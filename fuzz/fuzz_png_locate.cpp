// An image file into `tdh-vision locate`: read as the command reads it
// (app::read_image: PNG files only, a declared size beyond the decoder's
// limit refused, then cv::imread with IMREAD_UNCHANGED, so 16-bit, colour
// and alpha images arrive as they are), then the pipe locator on it as the
// left and the right image, with the default world's true model
// (fuzz/data/model.yaml). A bad image is a message or a
// PipeStatus::bad_image with a reason, never a crash.
#include "fuzz_common.hpp"
#include "tdh/config/model_file.hpp"
#include "tdh/vision/pipe_locator.hpp"
#include "image_input.hpp"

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
  const std::string file = fuzz::write_scratch(data, size, ".png");
  cv::Mat img;
  if (!app::read_image(file, "left", std::nullopt, img).empty()) return 0;  // refused with a message, as the command
  const vision::PipeResult r = locator.locate(img, img, 0.0, 0.0);
  if (r.status == vision::PipeStatus::bad_image && r.reason.empty()) fuzz::violated("bad_image without a reason");
  return 0;
}
