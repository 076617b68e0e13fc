#pragma once
// One interface for every stereo camera source: a synchronised pair of 8-bit
// mono images with the capture time (CLOCK_MONOTONIC, ns) and a frame id, and
// the small lifecycle every driver here has: open, start, read(timeout), stop.
// ReopeningSource adds the automatic reopen after a loss that a box running
// headless for months needs (DESIGN.md section 2).
#include "tdh/drivers/clock.hpp"

#include <opencv2/core.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace tdh::drivers::camera {

// Every capture timestamp is on the box's one clock (drivers::monotonic_ns).
using drivers::monotonic_ns;

// Joint values recorded with a frame (replay files, the simulator's truth).
struct JointSample {
  double theta1_rad = 0.0;
  double d2_m = 0.0;
  double theta3_rad = 0.0;
};

// One camera's part of a pair: who took the image and when, on its own clock.
struct CameraRecord {
  std::string serial;
  std::string firmware;
  std::uint64_t timestamp_ns = 0;  // the camera's timestamp of the image (its clock)
  std::uint64_t frame_id = 0;      // the camera's block id
  // The exposure and gain the camera was set to when it took the image
  // (read back from it; 0 when unknown).
  double exposure_us = 0.0, gain = 0.0;
};
struct CameraPairRecord {
  CameraRecord left, right;
  // The source's dropped images since start: no partner within the skew,
  // and missing packets (both cameras).
  std::uint64_t images_unpaired = 0, images_incomplete = 0;
};

struct StereoFrame {
  cv::Mat left;   // CV_8UC1
  cv::Mat right;  // CV_8UC1, same size
  std::int64_t capture_ns = 0;  // CLOCK_MONOTONIC at capture
  // The two cameras that took this pair (GigE Vision sources), for the
  // record and for the model's check that these are the calibrated cameras.
  std::optional<CameraPairRecord> cameras;
  std::uint64_t frame_id = 0;   // increasing per source; gaps mean dropped frames
  std::optional<JointSample> joints;
  // Whether each camera delivered its image: a pair from a two-camera source
  // where one camera failed carries the other's image and a black one, and
  // the failed side is flagged here (the shared-memory ring carries the flags).
  bool left_ok = true;
  bool right_ok = true;
};

enum class ReadStatus : std::uint8_t {
  ok = 0,
  timeout,  // no new frame within the timeout; the source is still healthy
  lost,     // the device or the writer went away, or a frame was unreadable: reopen
  end,      // a finite source (file, recording) has no more frames
};
const char* to_string(ReadStatus s);

struct SourceStatus {
  bool ok = true;
  std::string error;  // what failed, naming the device/file
  static SourceStatus success() { return {}; }
  static SourceStatus failure(std::string e) { return {false, std::move(e)}; }
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual std::string describe() const = 0;
  virtual SourceStatus open() = 0;
  virtual SourceStatus start() = 0;
  // Fills `out` with the next (newest) frame. Never returns a torn frame.
  virtual ReadStatus read(StereoFrame& out, std::chrono::milliseconds timeout) = 0;
  virtual void stop() = 0;
  // The reason of the last lost/failed read or open, for logs and status codes.
  virtual std::string last_error() const = 0;
  // Sets the exposure time (us) and gain of every camera of the source
  // together, for the box's auto-exposure; a source without the control
  // says so. It takes effect with the images taken after it
  // (CameraRecord::exposure_us tells which).
  virtual SourceStatus set_exposure(double exposure_us, double gain);
};

// Wraps a source; after a loss (or a failed open) it stops and reopens the
// inner source, at most once per reopen_interval, until it works again.
// read() reports `lost` while the source is down and `ok` once it is back.
class ReopeningSource : public FrameSource {
 public:
  ReopeningSource(std::unique_ptr<FrameSource> inner, std::chrono::milliseconds reopen_interval);
  std::string describe() const override;
  SourceStatus open() override;
  SourceStatus start() override;
  ReadStatus read(StereoFrame& out, std::chrono::milliseconds timeout) override;
  void stop() override;
  std::string last_error() const override;
  SourceStatus set_exposure(double exposure_us, double gain) override;

  long reopen_count() const { return reopens_; }
  bool up() const { return up_; }

 private:
  bool try_reopen();
  std::unique_ptr<FrameSource> inner_;
  std::chrono::milliseconds interval_;
  std::chrono::steady_clock::time_point last_attempt_{};
  bool started_ = false;
  bool up_ = false;
  long reopens_ = 0;
  std::string error_;
};

}  // namespace tdh::drivers::camera
