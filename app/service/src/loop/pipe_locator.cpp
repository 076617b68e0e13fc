// The pipe locator adapter on vision's PipeLocator (rebuilt per model: it
// precomputes the expected band widths from the model).
#include "tdh/service/frame_source.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <optional>

namespace tdh::service {

namespace {

class VisionPipeLocator : public PipeLocator {
 public:
  explicit VisionPipeLocator(const vision::PipeLocatorConfig& cfg) : cfg_(cfg) {}
  void set_model(const vision::StereoModel& model) override { locator_.emplace(model, cfg_); }
  PipeObservation locate(const cv::Mat& left, const cv::Mat& right, double theta1_rad,
                         double plane_height_m) override {
    PipeObservation o;
    if (!locator_) {
      o.why = "no model";
      return o;
    }
    vision::PipeResult r = locator_->locate(left, right, theta1_rad, plane_height_m);
    o.contrast_dn = r.contrast_dn;
    o.edges_left = {std::move(r.band_edges[0].first), std::move(r.band_edges[0].second)};
    o.edges_right = {std::move(r.band_edges[1].first), std::move(r.band_edges[1].second)};
    o.stands_m = std::move(r.stands_m);
    if (r.status != vision::PipeStatus::bad_image) o.exposure = r.exposure;
    if (r.diameter_m > 0.0) o.measured_diameter_m = r.diameter_m;
    if (!r.found()) {
      o.weak = r.status == vision::PipeStatus::low_confidence;
      o.why = std::string(vision::to_string(r.status)) + (r.reason.empty() ? "" : ": " + r.reason);
      return o;
    }
    o.found = true;
    o.grab_point_m = r.grab_point_m;
    o.axis_dir = r.axis_direction;
    o.stereo_points = static_cast<int>(r.points);
    o.fit_rms_m = r.rms_residual_m;
    o.quality = r.confidence;
    o.diameter_m = r.diameter_m;
    o.taper_per_m = r.taper_per_m;
    return o;
  }

 private:
  vision::PipeLocatorConfig cfg_;  // detect.pipe
  std::optional<vision::PipeLocator> locator_;
};

}  // namespace

std::unique_ptr<PipeLocator> make_pipe_locator(const vision::PipeLocatorConfig& cfg) {
  return std::make_unique<VisionPipeLocator>(cfg);
}

}  // namespace tdh::service
