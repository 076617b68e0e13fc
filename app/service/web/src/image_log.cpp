#include "tdh/web/image_log.hpp"

#include "tdh/config/atomic_file.hpp"
#include "tdh/config/model_file.hpp"
#include "tdh/config/yaml_reader.hpp"

#include <opencv2/imgcodecs.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <stdexcept>

namespace tdh::web {

namespace fs = std::filesystem;

ImageLogConfig load_image_log_config(const config::YamlReader& s) {
  s.reject_unknown_keys({"enabled", "dir", "quota_mb", "low_confidence", "min_interval_s", "fault_frames_after"});
  ImageLogConfig c;
  c.enabled = s.get_or<bool>("enabled", c.enabled);
  c.dir = s.get_or<std::string>("dir", c.dir);
  c.quota_mb = s.get_or<double>("quota_mb", c.quota_mb, {.min = 1.0, .max = 1e6});
  c.low_confidence = s.get_or<double>("low_confidence", c.low_confidence, {.min = 0.0, .max = 1.0});
  c.min_interval_s = s.get_or<double>("min_interval_s", c.min_interval_s, {.min = 0.0, .max = 3600});
  c.fault_frames_after = s.get_or<int>("fault_frames_after", c.fault_frames_after, {.min = 0, .max = 30});
  return c;
}

namespace {

std::uint64_t dir_bytes(const fs::path& d) {
  std::uint64_t n = 0;
  std::error_code ec;
  for (const auto& f : fs::directory_iterator(d, ec))
    if (f.is_regular_file(ec)) n += f.file_size(ec);
  return n;
}

// <stamp>-<frame>-<reason>: the reason is what follows the second dash.
std::string reason_of(const std::string& name) {
  const auto a = name.find('-');
  const auto b = a == std::string::npos ? a : name.find('-', a + 1);
  return b == std::string::npos ? std::string() : name.substr(b + 1);
}

bool safe_name(const std::string& s) {
  return !s.empty() && s.find('/') == std::string::npos && s.find("..") == std::string::npos && s[0] != '.';
}

}  // namespace

ImageLog::ImageLog(ImageLogConfig cfg) : cfg_(std::move(cfg)) {
  std::error_code ec;
  fs::create_directories(cfg_.dir, ec);
  if (ec) throw std::runtime_error("image log: cannot create " + cfg_.dir + ": " + ec.message());
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(cfg_.dir, ec)) {
    const std::string n = e.path().filename().string();
    if (!e.is_directory()) continue;
    if (n.rfind(".tmp-", 0) == 0) {  // an entry a crash left half-written
      fs::remove_all(e.path(), ec);
      continue;
    }
    names.push_back(n);
  }
  std::sort(names.begin(), names.end());
  for (const auto& n : names) {
    const std::uint64_t b = dir_bytes(fs::path(cfg_.dir) / n);
    entries_.push_back({n, reason_of(n), b});
    bytes_ += b;
  }
  enforce_quota();
  thread_ = std::thread([this] { run(); });
}

ImageLog::~ImageLog() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

bool ImageLog::due(const std::string& reason, double now_s) {
  for (auto& [r, t] : last_) {
    if (r != reason) continue;
    if (now_s - t < cfg_.min_interval_s) return false;
    t = now_s;
    return true;
  }
  last_.emplace_back(reason, now_s);
  return true;
}

bool ImageLog::offer(ImageRecord r) {
  {
    std::lock_guard lock(mutex_);
    if (queue_.size() >= cfg_.queue) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    queue_.push_back(std::move(r));
  }
  cv_.notify_one();
  return true;
}

void ImageLog::flush() {
  std::unique_lock lock(mutex_);
  idle_cv_.wait(lock, [&] { return queue_.empty() && !busy_; });
}

void ImageLog::run() {
  for (;;) {
    ImageRecord r;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, everything written
      r = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
    }
    try {
      write(r);
    } catch (const std::exception& e) {
      spdlog::error("image log: {}", e.what());
    }
    {
      std::lock_guard lock(mutex_);
      busy_ = false;
    }
    idle_cv_.notify_all();
  }
}

void ImageLog::write(const ImageRecord& r) {
  char stamp[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", std::gmtime(&now));
  // The sequence keeps names unique and in order within one second.
  const std::string name = std::string(stamp) + std::to_string(1000000 + seq_++ % 1000000).substr(1) + "-" +
                           std::to_string(r.frame_id) + "-" + r.reason;
  const fs::path tmp = fs::path(cfg_.dir) / (".tmp-" + name);
  const fs::path dst = fs::path(cfg_.dir) / name;
  fs::create_directories(tmp);
  if (!cv::imwrite((tmp / "left.png").string(), r.left) || !cv::imwrite((tmp / "right.png").string(), r.right)) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw std::runtime_error("cannot write the PNGs of " + name + " in " + cfg_.dir);
  }
  config::write_file_atomic((tmp / "result.json").string(), r.result_json + "\n");
  if (r.model) config::save_model((tmp / "model.yaml").string(), *r.model);
  // Room first, then the rename: the finished entries never exceed the quota.
  const std::uint64_t b = dir_bytes(tmp);
  enforce_quota(b);
  fs::rename(tmp, dst);
  {
    std::lock_guard lock(mutex_);
    entries_.push_back({name, r.reason, b});
    bytes_ += b;
  }
  written_.fetch_add(1, std::memory_order_relaxed);
}

void ImageLog::enforce_quota(std::uint64_t incoming) {
  const auto quota = static_cast<std::uint64_t>(cfg_.quota_mb * 1024.0 * 1024.0);
  for (;;) {
    std::string victim;
    {
      std::lock_guard lock(mutex_);
      if (bytes_ + incoming <= quota || entries_.empty()) return;
      victim = entries_.front().name;
      bytes_ -= entries_.front().bytes;
      entries_.erase(entries_.begin());
    }
    std::error_code ec;
    fs::remove_all(fs::path(cfg_.dir) / victim, ec);
    deleted_.fetch_add(1, std::memory_order_relaxed);
  }
}

std::vector<ImageLogEntry> ImageLog::entries() const {
  std::lock_guard lock(mutex_);
  return entries_;
}

std::uint64_t ImageLog::bytes() const {
  std::lock_guard lock(mutex_);
  return bytes_;
}

std::string ImageLog::file_path(const std::string& entry, const std::string& file) const {
  if (!safe_name(entry) || (file != "left.png" && file != "right.png" && file != "result.json" && file != "model.yaml"))
    return {};
  std::lock_guard lock(mutex_);
  for (const auto& e : entries_)
    if (e.name == entry) return (fs::path(cfg_.dir) / entry / file).string();
  return {};
}

}  // namespace tdh::web
