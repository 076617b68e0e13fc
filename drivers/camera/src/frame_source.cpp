#include "tdh/drivers/camera/frame_source.hpp"


#include <thread>
#include <time.h>

namespace tdh::drivers::camera {

const char* to_string(ReadStatus s) {
  switch (s) {
    case ReadStatus::ok: return "ok";
    case ReadStatus::timeout: return "timeout";
    case ReadStatus::lost: return "lost";
    case ReadStatus::end: return "end";
  }
  return "unknown";
}

SourceStatus FrameSource::set_exposure(double, double) {
  return SourceStatus::failure(describe() + ": has no exposure control");
}

ReopeningSource::ReopeningSource(std::unique_ptr<FrameSource> inner, std::chrono::milliseconds reopen_interval)
    : inner_(std::move(inner)), interval_(reopen_interval) {}

std::string ReopeningSource::describe() const { return inner_->describe(); }

SourceStatus ReopeningSource::open() {
  last_attempt_ = std::chrono::steady_clock::now();
  SourceStatus s = inner_->open();
  if (!s.ok) error_ = s.error;
  return s;
}

SourceStatus ReopeningSource::start() {
  started_ = true;
  SourceStatus s = inner_->start();
  up_ = s.ok;
  if (!s.ok) error_ = s.error;
  // A source that is not there yet is not an error: read() keeps trying.
  return SourceStatus::success();
}

bool ReopeningSource::try_reopen() {
  const auto now = std::chrono::steady_clock::now();
  if (now - last_attempt_ < interval_) return false;
  last_attempt_ = now;
  inner_->stop();
  SourceStatus s = inner_->open();
  if (s.ok) s = inner_->start();
  if (!s.ok) {
    error_ = s.error;
    return false;
  }
  ++reopens_;
  up_ = true;
  return true;
}

ReadStatus ReopeningSource::read(StereoFrame& out, std::chrono::milliseconds timeout) {
  if (!started_) return ReadStatus::lost;
  if (!up_ && !try_reopen()) {
    // Wait out the timeout (bounded by the reopen interval) so a caller's
    // loop does not spin while the camera is down.
    std::this_thread::sleep_for(std::min(timeout, interval_));
    return ReadStatus::lost;
  }
  const ReadStatus s = inner_->read(out, timeout);
  if (s == ReadStatus::lost) {
    up_ = false;
    error_ = inner_->last_error();
  }
  return s;
}

void ReopeningSource::stop() {
  started_ = false;
  up_ = false;
  inner_->stop();
}

std::string ReopeningSource::last_error() const { return error_; }

SourceStatus ReopeningSource::set_exposure(double exposure_us, double gain) {
  return inner_->set_exposure(exposure_us, gain);
}

}  // namespace tdh::drivers::camera
