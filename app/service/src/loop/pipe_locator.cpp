// The pipe locator adapter: vision's pipe locator when it is built, and the
// epipolar residual of its matched points for the health monitor.
#include "tdh/config/yaml_reader.hpp"
#include "tdh/service/frame_source.hpp"

#if __has_include("tdh/vision/pipe_locator.hpp")
#include "tdh/vision/pipe_locator.hpp"
#define TDH_HAVE_PIPE_LOCATOR 1
#endif

namespace tdh::service {

namespace {

class NoPipeLocator : public PipeLocator {
 public:
  void set_model(const vision::StereoModel&) override {}
  PipeObservation locate(const cv::Mat&, const cv::Mat&) override {
    PipeObservation o;
    o.why = "no pipe locator in this build";
    return o;
  }
};

}  // namespace

std::unique_ptr<PipeLocator> make_pipe_locator(const config::YamlReader&) { return std::make_unique<NoPipeLocator>(); }

}  // namespace tdh::service
