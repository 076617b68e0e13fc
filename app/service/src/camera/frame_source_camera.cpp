// The frame source adapter on drivers/camera: the configured source inside
// its ReopeningSource, which reopens it after a loss by itself; the loop
// judges camera-ok from the age of the last frame.
#include "tdh/config/yaml_reader.hpp"
#include "tdh/service/frame_source.hpp"

// The camera drivers' configuration entry point (drivers/camera, in progress
// while this was written); without it the service runs without cameras.
#if __has_include("tdh/drivers/camera/source_config.hpp")
#include "tdh/drivers/camera/source_config.hpp"
#define TDH_SERVICE_CAMERA_CONFIG 1
#else
#include "tdh/drivers/camera/frame_source.hpp"
#include "tdh/drivers/camera/shm_ring.hpp"
#endif

#include <chrono>
#include <thread>

namespace tdh::service {

namespace {

class CameraSource : public FrameSource {
 public:
  explicit CameraSource(std::unique_ptr<drivers::camera::ReopeningSource> src) : src_(std::move(src)) {}
  bool open() override {
    // A failed open is retried by the ReopeningSource on every read.
    (void)src_->open();
    (void)src_->start();
    return true;
  }
  FrameStatus next(StereoFrame& out, double timeout_s) override {
    const auto st = src_->read(frame_, std::chrono::milliseconds(static_cast<long>(timeout_s * 1000.0)));
    if (st != drivers::camera::ReadStatus::ok) {
      // lost / end: the source reopens itself; to the loop it is just no frame.
      if (st != drivers::camera::ReadStatus::timeout && timeout_s > 0.0)
        std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<long>(timeout_s * 1000.0)));
      return FrameStatus::timeout;
    }
    // Swap rather than share: frame_ then holds the loop's previous buffers,
    // which the next read fills in place when nothing else still holds them.
    cv::swap(out.left, frame_.left);
    cv::swap(out.right, frame_.right);
    out.capture_time_s = static_cast<double>(frame_.capture_ns) * 1e-9;
    out.id = frame_.frame_id;
    return FrameStatus::ok;
  }
  void close() override { src_->stop(); }
  std::string describe() const override { return src_->describe(); }

 private:
  std::unique_ptr<drivers::camera::ReopeningSource> src_;
  drivers::camera::StereoFrame frame_;
};

}  // namespace

std::unique_ptr<FrameSource> open_frame_source(const config::YamlReader& camera_section) {
#if defined(TDH_SERVICE_CAMERA_CONFIG)
  return std::make_unique<CameraSource>(drivers::camera::open_source_from_config(camera_section));
#else
  // Adapter until the drivers' config parser is in: the shared-memory source only.
  const config::YamlReader& r = camera_section;
  r.get_enum("source", {"shm"});
  drivers::camera::ShmSourceConfig sc;
  if (auto shm = r.optional_child("shm")) {
    sc.name = shm->get_or<std::string>("name", sc.name);
    sc.lost_after = std::chrono::milliseconds(static_cast<long>(shm->get_or("lost_after_s", 1.0, {0.01, 60.0}) * 1000.0));
  }
  const double reopen_s = r.get_or("reopen_interval_s", 1.0, {0.01, 60.0});
  return std::make_unique<CameraSource>(std::make_unique<drivers::camera::ReopeningSource>(
      std::make_unique<drivers::camera::ShmSource>(sc), std::chrono::milliseconds(static_cast<long>(reopen_s * 1000.0))));
#endif
}

}  // namespace tdh::service
