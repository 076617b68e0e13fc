#pragma once
// The image log: frame pairs worth a look later, kept in a ring on disk
// under a size quota. What is kept (the runner decides, with a rate limit
// per reason): frames where the pipe was not found or its confidence was
// low, calibration frames with LEDs rejected, and the frames around every
// fault (the one before it, the one at it and the next ones).
//
// Each entry is a directory <dir>/<UTC stamp>-<frame id>-<reason>/ with
// left.png, right.png (lossless, the camera's pixels), result.json (what the
// loop found, the joints at the capture, the gripper plane) and model.yaml
// (the model that was active), so `tdh-vision locate --model model.yaml
// --left left.png --right right.png --theta1 ... --plane-height ...`
// reproduces the result offline. An entry is written under a temporary name
// and renamed whole; the oldest entries are deleted to stay under the quota;
// what is on disk at start counts (the ring survives a restart).
//
// offer() is the loop's side: it moves the record into a bounded queue and
// returns at once; a full queue drops the record (counted). PNG encoding and
// the writes run on the log's own thread.
#include "tdh/vision/stereo_model.hpp"

#include <opencv2/core.hpp>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace tdh::config {
class YamlReader;
}

namespace tdh::web {

struct ImageLogConfig {
  bool enabled = false;
  std::string dir = "/var/lib/tdh-vision/images";
  double quota_mb = 500.0;
  double low_confidence = 0.8;     // a found pipe below this confidence is logged
  double min_interval_s = 2.0;     // per reason: a condition that lasts is logged this often at most
  int fault_frames_after = 2;      // frames logged after a fault entry (plus the one before and at it)
  std::size_t queue = 6;           // records waiting for the writer; more are dropped
};
ImageLogConfig load_image_log_config(const config::YamlReader& section);

struct ImageRecord {
  std::string reason;     // no_pipe, low_confidence, leds_rejected, fault_<name>, ...
  std::uint64_t frame_id = 0;
  double capture_time_s = 0.0;
  cv::Mat left, right;    // the runner's own copies
  std::string result_json;  // what the loop found, the joints, the plane (one JSON object)
  std::shared_ptr<const vision::StereoModel> model;
};

struct ImageLogEntry {
  std::string name;    // directory name
  std::string reason;
  std::uint64_t bytes = 0;
};

class ImageLog {
 public:
  explicit ImageLog(ImageLogConfig cfg);  // scans dir (creating it); throws naming it when it cannot
  ~ImageLog();
  ImageLog(const ImageLog&) = delete;
  ImageLog& operator=(const ImageLog&) = delete;

  // Loop side: never blocks on the disk. False: dropped (queue full).
  bool offer(ImageRecord r);
  // The loop's rate limit: whether `reason` may be logged at `now_s`, and if
  // so, marks it logged.
  bool due(const std::string& reason, double now_s);
  void flush();  // waits until the queue is written (tests, shutdown)

  std::vector<ImageLogEntry> entries() const;  // oldest first
  std::uint64_t bytes() const;
  std::uint64_t written() const { return written_.load(); }
  std::uint64_t dropped() const { return dropped_.load(); }
  std::uint64_t deleted() const { return deleted_.load(); }
  const ImageLogConfig& config() const { return cfg_; }
  // Path of a file of an entry, or "" when the entry or the file is not one of the log's.
  std::string file_path(const std::string& entry, const std::string& file) const;

 private:
  void run();
  void write(const ImageRecord& r);
  void enforce_quota(std::uint64_t incoming = 0);  // deletes the oldest until `incoming` more bytes fit
  ImageLogConfig cfg_;
  mutable std::mutex mutex_;
  std::condition_variable cv_, idle_cv_;
  std::deque<ImageRecord> queue_;
  bool busy_ = false, stop_ = false;
  std::vector<ImageLogEntry> entries_;  // guarded by mutex_
  std::uint64_t bytes_ = 0;
  std::vector<std::pair<std::string, double>> last_;  // reason, time (loop thread only)
  std::atomic<std::uint64_t> written_{0}, dropped_{0}, deleted_{0};
  std::uint64_t seq_ = 0;
  std::thread thread_;
};

}  // namespace tdh::web
