#pragma once
// Cameras through OpenCV VideoCapture: V4L2 devices, GStreamer pipelines and
// video files; either two captures (one per camera) or one side-by-side
// stream split in halves. Pairs are synchronised as well as the devices
// allow: both captures are grabbed back to back, then decoded, and the
// capture time is taken between the grabs. VideoCapture reads block (no
// timeout); a failed grab is a loss and the ReopeningSource reopens it.
#include "tdh/drivers/camera/frame_source.hpp"

#include <opencv2/videoio.hpp>

#include <string>

namespace tdh::drivers::camera {

struct VideoSourceConfig {
  enum class Layout { two_devices, side_by_side };
  enum class Api { any, v4l2, gstreamer, ffmpeg };
  Layout layout = Layout::two_devices;
  Api api = Api::any;
  std::string left = "/dev/video0";   // device path, device index ("0"), pipeline or file
  std::string right = "/dev/video1";  // unused for side_by_side
  int width = 640;                    // per camera; 0 = device default
  int height = 480;
  double fps = 30.0;                  // 0 = device default
  bool loop = false;                  // files: start again at the end
};

class VideoCaptureSource : public FrameSource {
 public:
  explicit VideoCaptureSource(VideoSourceConfig cfg);
  std::string describe() const override;
  SourceStatus open() override;
  SourceStatus start() override { return SourceStatus::success(); }
  ReadStatus read(StereoFrame& out, std::chrono::milliseconds timeout) override;
  void stop() override;
  std::string last_error() const override { return error_; }

 private:
  bool open_one(cv::VideoCapture& cap, const std::string& what);
  VideoSourceConfig cfg_;
  cv::VideoCapture left_, right_;
  std::uint64_t next_id_ = 0;
  std::string error_;
};

}  // namespace tdh::drivers::camera
