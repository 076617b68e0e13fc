#include "tdh/drivers/camera/video_source.hpp"

#include <opencv2/imgproc.hpp>

#include <cctype>

namespace tdh::drivers::camera {

namespace {

int api_id(VideoSourceConfig::Api a) {
  switch (a) {
    case VideoSourceConfig::Api::any: return cv::CAP_ANY;
    case VideoSourceConfig::Api::v4l2: return cv::CAP_V4L2;
    case VideoSourceConfig::Api::gstreamer: return cv::CAP_GSTREAMER;
    case VideoSourceConfig::Api::ffmpeg: return cv::CAP_FFMPEG;
  }
  return cv::CAP_ANY;
}

bool is_index(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

bool to_gray(const cv::Mat& in, cv::Mat& out) {
  if (in.empty()) return false;
  if (in.type() == CV_8UC1) out = in.clone();
  else if (in.type() == CV_8UC3) cv::cvtColor(in, out, cv::COLOR_BGR2GRAY);
  else if (in.type() == CV_8UC4) cv::cvtColor(in, out, cv::COLOR_BGRA2GRAY);
  else return false;
  return true;
}

}  // namespace

VideoCaptureSource::VideoCaptureSource(VideoSourceConfig cfg) : cfg_(std::move(cfg)) {}

std::string VideoCaptureSource::describe() const {
  return cfg_.layout == VideoSourceConfig::Layout::side_by_side ? "video " + cfg_.left + " (side by side)"
                                                                : "video " + cfg_.left + " + " + cfg_.right;
}

bool VideoCaptureSource::open_one(cv::VideoCapture& cap, const std::string& what) {
  const bool ok = is_index(what) ? cap.open(std::stoi(what), api_id(cfg_.api)) : cap.open(what, api_id(cfg_.api));
  if (!ok || !cap.isOpened()) {
    error_ = "cannot open camera " + what;
    return false;
  }
  const int w = cfg_.layout == VideoSourceConfig::Layout::side_by_side ? 2 * cfg_.width : cfg_.width;
  if (w > 0) cap.set(cv::CAP_PROP_FRAME_WIDTH, w);
  if (cfg_.height > 0) cap.set(cv::CAP_PROP_FRAME_HEIGHT, cfg_.height);
  if (cfg_.fps > 0) cap.set(cv::CAP_PROP_FPS, cfg_.fps);
  return true;
}

SourceStatus VideoCaptureSource::open() {
  stop();
  if (!open_one(left_, cfg_.left)) return SourceStatus::failure(error_);
  if (cfg_.layout == VideoSourceConfig::Layout::two_devices && !open_one(right_, cfg_.right)) {
    left_.release();
    return SourceStatus::failure(error_);
  }
  return SourceStatus::success();
}

void VideoCaptureSource::stop() {
  left_.release();
  right_.release();
}

ReadStatus VideoCaptureSource::read(StereoFrame& out, std::chrono::milliseconds) {
  if (!left_.isOpened()) {
    error_ = "camera " + cfg_.left + " not open";
    return ReadStatus::lost;
  }
  const bool two = cfg_.layout == VideoSourceConfig::Layout::two_devices;
  bool grabbed = left_.grab();
  const std::int64_t t = monotonic_ns();
  if (grabbed && two) grabbed = right_.grab();
  if (!grabbed) {
    // A file at its end is finite, a device that stops delivering is lost.
    const double pos = left_.get(cv::CAP_PROP_POS_FRAMES);
    const double count = left_.get(cv::CAP_PROP_FRAME_COUNT);
    if (count > 0 && pos >= count - 1) {
      if (cfg_.loop) {
        left_.set(cv::CAP_PROP_POS_FRAMES, 0);
        if (two) right_.set(cv::CAP_PROP_POS_FRAMES, 0);
        return ReadStatus::timeout;
      }
      return ReadStatus::end;
    }
    error_ = "grab failed on " + describe();
    return ReadStatus::lost;
  }
  cv::Mat l, r;
  if (!left_.retrieve(l) || (two && !right_.retrieve(r))) {
    error_ = "decode failed on " + describe();
    return ReadStatus::lost;
  }
  StereoFrame f;
  if (two) {
    if (!to_gray(l, f.left) || !to_gray(r, f.right)) {
      error_ = "unsupported pixel format from " + describe();
      return ReadStatus::lost;
    }
  } else {
    cv::Mat g;
    if (!to_gray(l, g) || g.cols % 2 != 0) {
      error_ = "side-by-side frame of odd width or unsupported format from " + cfg_.left;
      return ReadStatus::lost;
    }
    f.left = g(cv::Rect(0, 0, g.cols / 2, g.rows)).clone();
    f.right = g(cv::Rect(g.cols / 2, 0, g.cols / 2, g.rows)).clone();
  }
  f.capture_ns = t;
  f.frame_id = next_id_++;
  out = std::move(f);
  return ReadStatus::ok;
}

}  // namespace tdh::drivers::camera
