// The frame source adapter on drivers/camera: the configured source inside
// its ReopeningSource, which reopens it after a loss by itself (the one
// reopen timer, camera.reopen_interval_s); the cycle judges camera-ok from
// the age of the last pair and from the per-camera flags of the pair.
#include "tdh/drivers/camera/source_config.hpp"
#include "tdh/service/frame_source.hpp"

#include <chrono>
#include <thread>

namespace tdh::service {

namespace {

class CameraSource : public FrameSource {
 public:
  explicit CameraSource(std::unique_ptr<drivers::camera::ReopeningSource> src) : src_(std::move(src)) {}
  void open() override {
    // A failed open is retried by the ReopeningSource on every read.
    (void)src_->open();
    (void)src_->start();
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
    out.left_ok = frame_.left_ok;
    out.right_ok = frame_.right_ok;
    if (frame_.cameras) {
      out.cameras = {frame_.cameras->left.serial, frame_.cameras->right.serial};
      out.images_unpaired = frame_.cameras->images_unpaired;
      out.images_incomplete = frame_.cameras->images_incomplete;
      out.exposure_us[0] = frame_.cameras->left.exposure_us;
      out.exposure_us[1] = frame_.cameras->right.exposure_us;
      out.gain_db[0] = frame_.cameras->left.gain;
      out.gain_db[1] = frame_.cameras->right.gain;
    } else {
      out.cameras = {};
      out.images_unpaired.reset();
      out.images_incomplete.reset();
      out.exposure_us[0] = out.exposure_us[1] = out.gain_db[0] = out.gain_db[1] = 0.0;
    }
    return FrameStatus::ok;
  }
  void close() override { src_->stop(); }
  std::string describe() const override { return src_->describe(); }
  std::string set_exposure(double exposure_us, double gain_db) override {
    const drivers::camera::SourceStatus s = src_->set_exposure(exposure_us, gain_db);
    return s.ok ? std::string() : s.error;
  }

 private:
  std::unique_ptr<drivers::camera::ReopeningSource> src_;
  drivers::camera::StereoFrame frame_;
};

}  // namespace

std::unique_ptr<FrameSource> make_frame_source(const drivers::camera::CameraConfig& cfg) {
  return std::make_unique<CameraSource>(drivers::camera::make_source(cfg));
}

}  // namespace tdh::service
