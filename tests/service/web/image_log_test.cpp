// The image log on a real directory: entries are whole (PNG pair, result,
// model), the ring stays under its quota by deleting the oldest, what is on
// disk survives a restart (a half-written entry does not), the loop's side
// never waits for the disk, and only the log's own files are served.
#include "tdh/web/image_log.hpp"

#include "tdh/config/atomic_file.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <random>

namespace tdh::web {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("tdh-image-log-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

// Noise does not compress: each PNG is close to its raw size (76.8 kB).
ImageRecord record(std::uint64_t id, const std::string& reason, unsigned seed) {
  ImageRecord r;
  r.reason = reason;
  r.frame_id = id;
  r.left = cv::Mat(240, 320, CV_8UC1);
  r.right = cv::Mat(240, 320, CV_8UC1);
  std::mt19937 g(seed);
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      r.left.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(g());
      r.right.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(g());
    }
  r.result_json = R"({"reason": ")" + reason + R"(", "frame": )" + std::to_string(id) + "}";
  return r;
}

std::uint64_t disk_bytes(const fs::path& d) {
  std::uint64_t n = 0;
  for (const auto& f : fs::recursive_directory_iterator(d))
    if (f.is_regular_file()) n += f.file_size();
  return n;
}

TEST(ImageLog, AnEntryIsThePngPairAndTheResultPixelForPixel) {
  const fs::path d = fresh_dir("entry");
  ImageLogConfig c;
  c.enabled = true;
  c.dir = d.string();
  ImageLog log(c);
  const ImageRecord r = record(42, "no_band", 1);
  ASSERT_TRUE(log.offer(r));
  log.flush();
  ASSERT_EQ(log.entries().size(), 1u);
  const ImageLogEntry e = log.entries()[0];
  EXPECT_EQ(e.reason, "no_band");
  EXPECT_NE(e.name.find("-42-no_band"), std::string::npos) << e.name;
  const cv::Mat left = cv::imread(log.file_path(e.name, "left.png"), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(left.empty());
  EXPECT_EQ(cv::norm(left, r.left, cv::NORM_INF), 0.0);  // lossless: locate sees the loop's pixels
  EXPECT_EQ(config::read_file(log.file_path(e.name, "result.json")), r.result_json + "\n");
  EXPECT_EQ(log.bytes(), disk_bytes(d));
  fs::remove_all(d);
}

TEST(ImageLog, StaysUnderItsQuotaByDroppingTheOldest) {
  const fs::path d = fresh_dir("quota");
  ImageLogConfig c;
  c.enabled = true;
  c.dir = d.string();
  c.quota_mb = 1.0;  // about six entries of 2 x 77 kB
  ImageLog log(c);
  for (unsigned i = 0; i < 20; ++i) {
    while (!log.offer(record(i, "low_confidence", i))) log.flush();
  }
  log.flush();
  EXPECT_EQ(log.written(), 20u);
  EXPECT_LE(disk_bytes(d), static_cast<std::uint64_t>(1024 * 1024));
  EXPECT_GE(log.entries().size(), 5u);
  EXPECT_EQ(log.deleted(), 20u - log.entries().size());
  EXPECT_NE(log.entries().back().name.find("-19-"), std::string::npos);  // the newest kept
  EXPECT_EQ(log.entries().front().name.find("-0-"), std::string::npos);  // the oldest gone
  fs::remove_all(d);
}

TEST(ImageLog, SurvivesARestartAndDropsHalfWrittenEntries) {
  const fs::path d = fresh_dir("restart");
  ImageLogConfig c;
  c.enabled = true;
  c.dir = d.string();
  c.quota_mb = 1.0;
  std::vector<std::string> before;
  {
    ImageLog log(c);
    for (unsigned i = 0; i < 3; ++i) log.offer(record(i, "leds_rejected", i));
    log.flush();
    for (const auto& e : log.entries()) before.push_back(e.name);
  }
  fs::create_directories(d / ".tmp-20261217T000000Z000099-7-no_band");  // a crash while writing
  ImageLog log(c);
  ASSERT_EQ(log.entries().size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(log.entries()[i].name, before[i]);
  EXPECT_FALSE(fs::exists(d / ".tmp-20261217T000000Z000099-7-no_band"));
  EXPECT_EQ(log.bytes(), disk_bytes(d));
  // The quota counts what was already there.
  for (unsigned i = 10; i < 20; ++i)
    while (!log.offer(record(i, "no_band", i))) log.flush();
  log.flush();
  EXPECT_LE(disk_bytes(d), static_cast<std::uint64_t>(1024 * 1024));
  EXPECT_EQ(log.file_path(before[0], "left.png"), "");  // the oldest went first
  fs::remove_all(d);
}

TEST(ImageLog, TheLoopSideNeverWaitsAndIsRateLimited) {
  const fs::path d = fresh_dir("queue");
  ImageLogConfig c;
  c.enabled = true;
  c.dir = d.string();
  c.queue = 2;
  c.min_interval_s = 1.0;
  ImageLog log(c);
  int accepted = 0;
  for (unsigned i = 0; i < 10; ++i) accepted += log.offer(record(i, "no_band", i));
  EXPECT_LT(accepted, 10);
  EXPECT_EQ(log.dropped(), static_cast<std::uint64_t>(10 - accepted));
  EXPECT_TRUE(log.due("no_band", 100.0));
  EXPECT_FALSE(log.due("no_band", 100.5));
  EXPECT_TRUE(log.due("low_confidence", 100.5));  // per reason
  EXPECT_TRUE(log.due("no_band", 101.0));
  log.flush();
  fs::remove_all(d);
}

TEST(ImageLog, ServesOnlyItsOwnFiles) {
  const fs::path d = fresh_dir("paths");
  ImageLogConfig c;
  c.enabled = true;
  c.dir = d.string();
  ImageLog log(c);
  log.offer(record(1, "no_band", 1));
  log.flush();
  const std::string name = log.entries()[0].name;
  EXPECT_NE(log.file_path(name, "right.png"), "");
  EXPECT_EQ(log.file_path(name, "../../etc/passwd"), "");
  EXPECT_EQ(log.file_path("..", "left.png"), "");
  EXPECT_EQ(log.file_path("not-an-entry", "left.png"), "");
  fs::remove_all(d);
}

}  // namespace
}  // namespace tdh::web
