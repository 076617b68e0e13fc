#pragma once
// The simulator's camera feed: a POSIX shared-memory ring of frame slots.
//
// Layout: a header (magic, version, image size, slot count, the count of
// frames written so far) and `slots` slots, each a small header (sequence,
// frame index, frame id, capture time, joints, per-camera valid flags) followed by the left and right
// pixels. Each slot is a seqlock: the writer makes its sequence odd, copies,
// then makes it even again; a reader copies the slot and accepts it only if
// the sequence was even and unchanged across the copy and the slot still
// holds the frame it wanted. A writer overtaking a reader therefore costs a
// retry, never a torn frame. Readers always take the newest frame.
#include "tdh/drivers/camera/frame_source.hpp"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

namespace tdh::drivers::camera {

struct ShmRingLayout;

// Creates (replacing any stale one) and owns the segment; unlinks it on destruction.
class ShmRingWriter {
 public:
  ShmRingWriter(std::string name, int width, int height, int slots = 4);
  ~ShmRingWriter();
  ShmRingWriter(const ShmRingWriter&) = delete;
  ShmRingWriter& operator=(const ShmRingWriter&) = delete;

  bool ok() const { return base_ != nullptr; }
  const std::string& error() const { return error_; }
  // Publishes a frame; false when the images do not match the ring's size/type.
  bool write(const StereoFrame& frame);
  std::uint64_t frames_written() const;

 private:
  std::string name_;
  std::string error_;
  void* base_ = nullptr;
  std::size_t bytes_ = 0;
  int width_, height_, slots_;
};

struct ShmSourceConfig {
  std::string name = "/tdh_cameras";
  // No new frame for this long means the simulator is gone (or restarted with a
  // new segment): report `lost` so that the segment is reopened.
  std::chrono::milliseconds lost_after{1000};
};

class ShmSource : public FrameSource {
 public:
  explicit ShmSource(ShmSourceConfig cfg);
  ~ShmSource() override;
  std::string describe() const override { return "shared memory " + cfg_.name; }
  SourceStatus open() override;
  SourceStatus start() override;
  // Copies the newest frame into `out`, reusing its two images when they
  // have the ring's size and type and are not shared with another cv::Mat
  // (no allocation in a steady read loop); a shared or mis-sized image is
  // replaced by a fresh one, so copies held elsewhere never change. On any
  // status but ok the pixels of `out` are unspecified (a discarded torn copy
  // may be in them); its id, time and joints are left as they were.
  ReadStatus read(StereoFrame& out, std::chrono::milliseconds timeout) override;
  void stop() override;
  std::string last_error() const override { return error_; }

  long torn_retries() const { return torn_; }   // copies discarded because the writer overtook
  long skipped_frames() const { return skipped_; }  // frames never read (the reader was slower)

 private:
  void unmap();
  ShmSourceConfig cfg_;
  std::string error_;
  const void* base_ = nullptr;
  std::size_t bytes_ = 0;
  int width_ = 0, height_ = 0, slots_ = 0;
  std::uint64_t next_index_ = 0;  // frames [0, next_index_) have been seen
  std::chrono::steady_clock::time_point last_new_{};
  long torn_ = 0;
  long skipped_ = 0;
};

}  // namespace tdh::drivers::camera
