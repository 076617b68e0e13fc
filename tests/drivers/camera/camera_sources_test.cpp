#include "tdh/drivers/camera/frame_source.hpp"
#include "tdh/drivers/camera/replay.hpp"
#include "tdh/drivers/camera/shm_ring.hpp"
#include "tdh/drivers/camera/source_config.hpp"
#include "tdh/drivers/camera/video_source.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>
#include <unistd.h>

#if defined(__SANITIZE_ADDRESS__)
// Under AddressSanitizer (scripts/test.sh): cv::VideoCapture tries OpenCV's
// gphoto2 backend, whose USB port driver leaks libusb's device list
// (scripts/lsan.supp). That driver is built without frame pointers, so
// LeakSanitizer's fast unwinder stops inside it and the suppression cannot
// see the function it names; the slow unwinder gives the whole stack. This
// binary's allocations are few enough for it.
extern "C" const char* __lsan_default_options() { return "fast_unwind_on_malloc=0"; }
#endif

namespace tdh::drivers::camera {
namespace {

using namespace std::chrono_literals;

std::string temp_dir(const std::string& name) {
  const std::string d = "/tmp/tdh_camera_test_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(d);
  return d;
}

// A frame whose every pixel encodes its id, so a torn copy (left half of one
// frame, right half of another) is visible.
StereoFrame coded_frame(std::uint64_t id, int w = 64, int h = 48) {
  StereoFrame f;
  f.left = cv::Mat(h, w, CV_8UC1, cv::Scalar(static_cast<double>(id % 251)));
  f.right = cv::Mat(h, w, CV_8UC1, cv::Scalar(static_cast<double>((id * 7) % 251)));
  f.frame_id = id;
  f.capture_ns = monotonic_ns();
  f.joints = JointSample{0.001 * id, 0.5, -1.5};
  return f;
}

bool consistent(const StereoFrame& f) {
  double lmin, lmax, rmin, rmax;
  cv::minMaxLoc(f.left, &lmin, &lmax);
  cv::minMaxLoc(f.right, &rmin, &rmax);
  return lmin == lmax && rmin == rmax && lmin == static_cast<double>(f.frame_id % 251) &&
         rmin == static_cast<double>((f.frame_id * 7) % 251);
}

TEST(ShmRing, ReaderGetsTheNewestFrameWithItsTimestampIdAndJoints) {
  const std::string name = "/tdh_cam_unit_" + std::to_string(getpid());
  ShmRingWriter w(name, 64, 48, 3);
  ASSERT_TRUE(w.ok()) << w.error();
  ShmSource src({name, 500ms});
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  EXPECT_EQ(src.read(f, 20ms), ReadStatus::timeout);
  for (std::uint64_t i = 10; i < 15; ++i) ASSERT_TRUE(w.write(coded_frame(i)));
  ASSERT_EQ(src.read(f, 20ms), ReadStatus::ok);
  EXPECT_EQ(f.frame_id, 14u);
  EXPECT_TRUE(consistent(f));
  ASSERT_TRUE(f.joints);
  EXPECT_DOUBLE_EQ(f.joints->theta1_rad, 0.014);
  EXPECT_EQ(src.skipped_frames(), 4);
  EXPECT_FALSE(w.write(coded_frame(1, 32, 48))) << "wrong size is refused";
}

TEST(ShmRing, ReadReusesTheCallersBuffersUnlessAnotherMatSharesThem) {
  const std::string name = "/tdh_cam_reuse_" + std::to_string(getpid());
  ShmRingWriter w(name, 64, 48, 3);
  ASSERT_TRUE(w.ok()) << w.error();
  ShmSource src({name, 500ms});
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  ASSERT_TRUE(w.write(coded_frame(1)));
  ASSERT_EQ(src.read(f, 20ms), ReadStatus::ok);
  const std::uint8_t* left_buf = f.left.data;
  const std::uint8_t* right_buf = f.right.data;
  ASSERT_TRUE(w.write(coded_frame(2)));
  ASSERT_EQ(src.read(f, 20ms), ReadStatus::ok);
  EXPECT_EQ(f.left.data, left_buf) << "a sole-owner image of the right size is filled in place";
  EXPECT_EQ(f.right.data, right_buf);
  EXPECT_TRUE(consistent(f));
  EXPECT_EQ(f.frame_id, 2u);

  // A shallow copy kept by the caller (as a service keeps its last frame)
  // must keep the old pixels: the read gives `f` a new buffer instead.
  const StereoFrame kept = f;
  ASSERT_TRUE(w.write(coded_frame(3)));
  ASSERT_EQ(src.read(f, 20ms), ReadStatus::ok);
  EXPECT_NE(f.left.data, kept.left.data);
  EXPECT_TRUE(consistent(f));
  EXPECT_TRUE(consistent(kept)) << "the kept copy still holds frame 2";
  EXPECT_EQ(kept.frame_id, 2u);

  // A frame without joints clears those of the previous one.
  StereoFrame nj = coded_frame(4);
  nj.joints.reset();
  ASSERT_TRUE(w.write(nj));
  ASSERT_EQ(src.read(f, 20ms), ReadStatus::ok);
  EXPECT_FALSE(f.joints.has_value());

  // A wrong-sized image is replaced, not written past its end.
  f.left = cv::Mat(8, 8, CV_8UC1);
  ASSERT_TRUE(w.write(coded_frame(5)));
  ASSERT_EQ(src.read(f, 20ms), ReadStatus::ok);
  EXPECT_EQ(f.left.cols, 64);
  EXPECT_TRUE(consistent(f));
}

TEST(ShmRing, AWriterOvertakingTheReaderNeverYieldsATornFrame) {
  const std::string name = "/tdh_cam_race_" + std::to_string(getpid());
  ShmRingWriter w(name, 320, 240, 2);  // two slots: the writer laps the reader constantly
  ASSERT_TRUE(w.ok());
  ShmSource src({name, 1000ms});
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    std::uint64_t i = 0;
    const StereoFrame base = coded_frame(0, 320, 240);
    while (!done) {
      StereoFrame f = coded_frame(i++, 320, 240);
      w.write(f);
    }
  });
  int ok = 0, torn = 0;
  std::uint64_t last = 0;
  for (int k = 0; k < 300; ++k) {
    StereoFrame f;
    if (src.read(f, 100ms) != ReadStatus::ok) continue;
    ++ok;
    if (!consistent(f)) ++torn;
    EXPECT_GE(f.frame_id, last);
    last = f.frame_id;
  }
  done = true;
  writer.join();
  EXPECT_GT(ok, 100);
  EXPECT_EQ(torn, 0);
  std::printf("reads %d, torn copies discarded %ld, frames skipped %ld\n", ok, src.torn_retries(), src.skipped_frames());
}

TEST(ShmRing, ASilentWriterIsALossAndTheReopeningSourceRecoversFromARestart) {
  const std::string name = "/tdh_cam_reopen_" + std::to_string(getpid());
  auto w = std::make_unique<ShmRingWriter>(name, 64, 48, 3);
  ReopeningSource src(std::make_unique<ShmSource>(ShmSourceConfig{name, 100ms}), 50ms);
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  w->write(coded_frame(1));
  ASSERT_EQ(src.read(f, 50ms), ReadStatus::ok);
  // The simulator dies and comes back with a fresh segment.
  w.reset();
  ReadStatus s = ReadStatus::ok;
  for (int i = 0; i < 20 && s != ReadStatus::lost; ++i) s = src.read(f, 20ms);
  EXPECT_EQ(s, ReadStatus::lost);
  w = std::make_unique<ShmRingWriter>(name, 64, 48, 3);
  bool back = false;
  for (int i = 0; i < 100 && !back; ++i) {
    w->write(coded_frame(100 + static_cast<std::uint64_t>(i)));
    back = src.read(f, 10ms) == ReadStatus::ok;
  }
  EXPECT_TRUE(back);
  EXPECT_GE(src.reopen_count(), 1);
  EXPECT_TRUE(consistent(f));
}

TEST(Replay, RecorderOutputPlaysBackFrameForFrameAndATruncatedPngIsALossNotACrash) {
  const std::string dir = temp_dir("replay");
  {
    Recorder rec(dir);
    ASSERT_TRUE(rec.ok()) << rec.error();
    for (std::uint64_t i = 0; i < 5; ++i) {
      StereoFrame f = coded_frame(i);
      f.capture_ns = 1000000000LL + static_cast<std::int64_t>(i) * 33000000LL;
      if (i == 3) f.joints.reset();
      ASSERT_TRUE(rec.write(f));
    }
  }
  ReplaySource src({dir, false, false});
  ASSERT_TRUE(src.open().ok) << src.last_error();
  ASSERT_TRUE(src.start().ok);
  EXPECT_EQ(src.frame_count(), 5u);
  StereoFrame f;
  for (std::uint64_t i = 0; i < 5; ++i) {
    ASSERT_EQ(src.read(f, 100ms), ReadStatus::ok) << src.last_error();
    EXPECT_EQ(f.frame_id, i);
    EXPECT_EQ(f.capture_ns, 1000000000LL + static_cast<std::int64_t>(i) * 33000000LL);
    EXPECT_TRUE(consistent(f));
    EXPECT_EQ(f.joints.has_value(), i != 3);
  }
  EXPECT_EQ(src.read(f, 100ms), ReadStatus::end);

  // Truncate one PNG: the replay reports a loss naming the file.
  const std::string png = dir + "/00000002_l.png";
  std::filesystem::resize_file(png, std::filesystem::file_size(png) / 2);
  ASSERT_TRUE(src.start().ok);
  ASSERT_EQ(src.read(f, 100ms), ReadStatus::ok);
  ASSERT_EQ(src.read(f, 100ms), ReadStatus::ok);
  EXPECT_EQ(src.read(f, 100ms), ReadStatus::lost);
  EXPECT_NE(src.last_error().find("00000002_l.png"), std::string::npos);
  EXPECT_EQ(src.read(f, 100ms), ReadStatus::ok);

  // A frame that is not a PNG (here a DICOM header, whose decoder aborts the
  // process on a short file) is a loss naming it, never handed to a decoder.
  {
    std::ofstream(dir + "/00000004_r.png", std::ios::binary | std::ios::trunc)
        << std::string(128, '\xff') << "DICM" << '\xff';
  }
  ASSERT_TRUE(src.start().ok);
  for (int i = 0; i < 4; ++i) src.read(f, 100ms);
  EXPECT_EQ(src.read(f, 100ms), ReadStatus::lost);
  EXPECT_NE(src.last_error().find("00000004_r.png"), std::string::npos) << src.last_error();
  std::filesystem::remove_all(dir);
}

TEST(Replay, ABadIndexNamesTheFileAndLine) {
  const std::string dir = temp_dir("badcsv");
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/frames.csv") << "frame_id,capture_ns,left,right,theta1_rad,d2_m,theta3_rad\n1,abc,l.png,r.png,,,\n";
  ReplaySource src({dir, false, false});
  const SourceStatus s = src.open();
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("frames.csv:2"), std::string::npos) << s.error;
  std::filesystem::remove_all(dir);
}

TEST(VideoCapture, ASideBySideVideoFileIsSplitIntoTwoMonoImages) {
  const std::string dir = temp_dir("video");
  std::filesystem::create_directories(dir);
  const std::string file = dir + "/sbs.avi";
  {
    cv::VideoWriter vw(file, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(128, 48),
                       true);
    ASSERT_TRUE(vw.isOpened());
    for (int i = 0; i < 4; ++i) {
      cv::Mat f(48, 128, CV_8UC3, cv::Scalar(40, 40, 40));
      f(cv::Rect(64, 0, 64, 48)).setTo(cv::Scalar(200, 200, 200));
      vw.write(f);
    }
  }
  VideoSourceConfig cfg;
  cfg.layout = VideoSourceConfig::Layout::side_by_side;
  cfg.left = file;
  cfg.width = 0;
  cfg.height = 0;
  cfg.fps = 0;
  VideoCaptureSource src(cfg);
  ASSERT_TRUE(src.open().ok) << src.last_error();
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  int n = 0;
  std::uint64_t last_id = 0;
  std::int64_t last_t = 0;
  for (int i = 0; i < 10; ++i) {
    const ReadStatus s = src.read(f, 100ms);
    if (s == ReadStatus::end) break;
    ASSERT_EQ(s, ReadStatus::ok) << src.last_error();
    EXPECT_EQ(f.left.type(), CV_8UC1);
    EXPECT_EQ(f.left.cols, 64);
    EXPECT_EQ(f.right.cols, 64);
    EXPECT_NEAR(cv::mean(f.left)[0], 40, 8);
    EXPECT_NEAR(cv::mean(f.right)[0], 200, 8);
    if (n > 0) {
      EXPECT_EQ(f.frame_id, last_id + 1);
      EXPECT_GE(f.capture_ns, last_t);
    }
    last_id = f.frame_id;
    last_t = f.capture_ns;
    ++n;
  }
  EXPECT_EQ(n, 4);
  VideoSourceConfig missing;
  missing.left = dir + "/none.avi";
  missing.right = dir + "/none2.avi";
  VideoCaptureSource bad(missing);
  EXPECT_FALSE(bad.open().ok);
  std::filesystem::remove_all(dir);
}

TEST(CameraConfig, ParsesEachSourceAndNamesTheBadKey) {
  auto r = config::YamlReader::load_string(
      "camera:\n  source: replay\n  reopen_interval_s: 0.5\n  replay: {dir: /tmp/x, loop: true}\n", "vision.yaml");
  const CameraConfig c = parse_camera_config(r.child("camera"));
  EXPECT_EQ(c.kind, CameraConfig::Kind::replay);
  EXPECT_EQ(c.reopen_interval, 500ms);
  EXPECT_EQ(c.replay.dir, "/tmp/x");
  EXPECT_TRUE(c.replay.loop);
  auto bad = config::YamlReader::load_string("camera:\n  source: shm\n  shm: {name: no_slash}\n", "vision.yaml");
  try {
    parse_camera_config(bad.child("camera"));
    FAIL() << "expected a ConfigError";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("camera.shm.name"), std::string::npos) << e.what();
  }
  auto typo = config::YamlReader::load_string("camera:\n  source: video\n  vidoe: {}\n", "vision.yaml");
  EXPECT_THROW(parse_camera_config(typo.child("camera")), config::ConfigError);
  auto src = open_source_from_config(
      config::YamlReader::load_string("camera:\n  source: shm\n", "vision.yaml").child("camera"));
  EXPECT_EQ(src->describe(), "shared memory /tdh_cameras");
}

}  // namespace
}  // namespace tdh::drivers::camera
