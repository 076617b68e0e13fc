#pragma once
// Recordings: a directory of PNG pairs plus `frames.csv` with one line per
// frame:
//   frame_id,capture_ns,left,right,theta1_rad,d2_m,theta3_rad
// (file names relative to the directory; the joint columns are empty when
// unknown). The Recorder writes any running source in this format; the
// ReplaySource plays it back, paced by the recorded timestamps or as fast as
// it is read.
#include "tdh/drivers/camera/frame_source.hpp"

#include <cstdio>
#include <string>
#include <vector>

namespace tdh::drivers::camera {

struct ReplayConfig {
  std::string dir;
  bool loop = false;
  bool realtime = true;  // sleep so that frames come at their recorded intervals
};

class ReplaySource : public FrameSource {
 public:
  explicit ReplaySource(ReplayConfig cfg);
  std::string describe() const override { return "replay " + cfg_.dir; }
  SourceStatus open() override;  // reads and validates frames.csv
  SourceStatus start() override;
  // Frames get fresh CLOCK_MONOTONIC capture times when realtime (the
  // recorded times are kept as offsets); an unreadable or truncated PNG
  // gives `lost` with the file named in last_error().
  ReadStatus read(StereoFrame& out, std::chrono::milliseconds timeout) override;
  void stop() override {}
  std::string last_error() const override { return error_; }
  std::size_t frame_count() const { return rows_.size(); }

 private:
  struct Row {
    std::uint64_t frame_id;
    std::int64_t capture_ns;
    std::string left, right;
    std::optional<JointSample> joints;
  };
  ReplayConfig cfg_;
  std::vector<Row> rows_;
  std::size_t next_ = 0;
  std::int64_t t0_recorded_ = 0;
  std::int64_t t0_now_ = 0;
  std::string error_;
};

class Recorder {
 public:
  // Creates the directory (and parents) and frames.csv; ok() tells whether it worked.
  explicit Recorder(std::string dir);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;
  bool ok() const { return csv_ != nullptr; }
  const std::string& error() const { return error_; }
  bool write(const StereoFrame& f);
  long frames() const { return frames_; }

 private:
  std::string dir_;
  std::FILE* csv_ = nullptr;
  std::string error_;
  long frames_ = 0;
};

// Reads frames from `source` (opened and started) into `recorder` until
// `max_frames` frames are written or the source ends; returns the count.
long record(FrameSource& source, Recorder& recorder, long max_frames, std::chrono::milliseconds timeout);

}  // namespace tdh::drivers::camera
