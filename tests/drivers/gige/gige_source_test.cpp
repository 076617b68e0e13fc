// GigeSource against two of Aravis' fake GigE Vision cameras in this
// process's own network namespace (gige_main.cpp): real GVCP control
// and GVSP streams over UDP on 127.0.0.1 and 127.0.0.2.
#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/camera/gige_source.hpp"
#include "tdh/drivers/camera/source_config.hpp"
#include "tdh/sim/feed/gige_camera.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/vision/image_view.hpp"
#include "tdh/vision/pipe_locator.hpp"

#include <arv.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <thread>

namespace {

using namespace tdh::drivers::camera;
using tdh::sim::feed::FakeImageRequest;
using tdh::sim::feed::GigeFakeCamera;
using namespace std::chrono_literals;

constexpr int kSensorW = 1280, kSensorH = 960;

// Each image says what it is: bytes 0-7 the CLOCK_MONOTONIC instant the
// camera took it (so the pixels of a pair can be checked against its
// timestamps), then the ROI offset, exposure and gain the camera was set to.
struct Pattern {
  std::int64_t stamp_offset_ns = 0;  // added to the stamp: a camera with a shifted clock
  std::int64_t operator()(const FakeImageRequest& r, std::uint8_t* px) const {
    std::memset(px, 100, static_cast<size_t>(r.width) * r.height);
    std::memcpy(px, &r.now_ns, 8);
    px[8] = static_cast<std::uint8_t>(r.offset_x);
    px[9] = static_cast<std::uint8_t>(r.offset_y);
    px[10] = static_cast<std::uint8_t>(r.exposure_us / 100.0);
    px[11] = static_cast<std::uint8_t>(r.gain);
    return r.now_ns + stamp_offset_ns;
  }
};

// The instant written in the image.
std::int64_t taken_ns(const cv::Mat& m) {
  std::int64_t s = 0;
  std::memcpy(&s, m.data, 8);
  return s;
}

// The two images of a pair were taken within the skew, and each is the
// image its record's timestamp describes.
void expect_one_instant(const StereoFrame& f, std::int64_t max_skew_ns) {
  EXPECT_LE(std::llabs(taken_ns(f.left) - taken_ns(f.right)), max_skew_ns);
  ASSERT_TRUE(f.cameras.has_value());
  EXPECT_EQ(static_cast<std::uint64_t>(taken_ns(f.left)), f.cameras->left.timestamp_ns);
  EXPECT_EQ(static_cast<std::uint64_t>(taken_ns(f.right)), f.cameras->right.timestamp_ns);
}

std::unique_ptr<GigeFakeCamera> fake(const std::string& address, const std::string& serial, Pattern p = {}) {
  auto c = std::make_unique<GigeFakeCamera>(address, serial, kSensorW, kSensorH, p);
  EXPECT_TRUE(c->running()) << address;
  return c;
}

GigeSourceConfig config() {
  GigeSourceConfig c;
  c.left = {"127.0.0.1", "CAM-L"};
  c.right = {"127.0.0.2", "CAM-R"};
  c.width = 640;
  c.height = 480;
  c.offset_x = 32;
  c.offset_y = 16;
  c.exposure_us = 5000;
  c.gain = 2;
  // The fake cameras are threads of this process on a shared 2-core
  // machine: under load they take a trigger up to several milliseconds apart
  // (cameras on the rig, microseconds). 10 ms is still far from the 50 ms
  // between two triggers, so no image can pair with another trigger's.
  c.trigger_rate_hz = 20.0;
  c.max_skew = 10ms;
  // A camera is lost after 1 s without a complete image: on a loaded
  // 2-core machine the fake cameras' threads can stall for a few hundred ms.
  c.lost_after = 1000ms;
  c.reconnect_interval = 200ms;
  return c;
}

// Reads until `n` frames satisfying `want` came, or `limit` passed.
template <typename F>
int read_until(GigeSource& src, int n, std::chrono::milliseconds limit, F want) {
  const auto end = std::chrono::steady_clock::now() + limit;
  int got = 0;
  StereoFrame f;
  while (got < n && std::chrono::steady_clock::now() < end) {
    if (src.read(f, 100ms) == ReadStatus::ok && want(f)) ++got;
  }
  return got;
}

TEST(GigeSource, OpensBothByAddressSetsThemAndPairsTheirImages) {
  auto left = fake("127.0.0.1", "CAM-L");
  auto right = fake("127.0.0.2", "CAM-R");
  GigeSource src(config());
  const SourceStatus st = src.open();
  ASSERT_TRUE(st.ok) << st.error;
  // The settings are in the devices' registers.
  for (GigeFakeCamera* c : {left.get(), right.get()}) {
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_WIDTH), 640u);
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_HEIGHT), 480u);
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_X_OFFSET), 32u);
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_Y_OFFSET), 16u);
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US), 5000u);
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_GAIN_RAW), 2u);
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE), 1u);  // On: software trigger
    EXPECT_EQ(c->register_value(ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT), static_cast<std::uint32_t>(ARV_PIXEL_FORMAT_MONO_8));
  }
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  std::uint64_t last_id = 0;
  int pairs = 0;
  const auto end = std::chrono::steady_clock::now() + 5s;
  while (pairs < 20 && std::chrono::steady_clock::now() < end) {
    if (src.read(f, 200ms) != ReadStatus::ok) continue;
    ++pairs;
    ASSERT_TRUE(f.left_ok && f.right_ok);
    ASSERT_EQ(f.left.cols, 640);
    ASSERT_EQ(f.left.rows, 480);
    ASSERT_EQ(f.right.size(), f.left.size());
    // One trigger, both images; and the settings as taken.
    expect_one_instant(f, 10'000'000);
    EXPECT_EQ(f.left.at<std::uint8_t>(0, 8), 32);
    EXPECT_EQ(f.left.at<std::uint8_t>(0, 9), 16);
    EXPECT_EQ(f.right.at<std::uint8_t>(0, 10), 50);
    EXPECT_EQ(f.right.at<std::uint8_t>(0, 11), 2);
    ASSERT_TRUE(f.cameras.has_value());
    EXPECT_EQ(f.cameras->left.serial, "CAM-L");
    EXPECT_EQ(f.cameras->right.serial, "CAM-R");
    EXPECT_FALSE(f.cameras->left.firmware.empty());
    const auto skew = static_cast<std::int64_t>(f.cameras->right.timestamp_ns - f.cameras->left.timestamp_ns);
    EXPECT_LE(std::llabs(skew), 10'000'000);
    // The capture instant is the cameras' (CLOCK_MONOTONIC here), before now.
    EXPECT_LE(f.capture_ns, monotonic_ns());
    EXPECT_GT(f.capture_ns, monotonic_ns() - 1'000'000'000);
    EXPECT_GT(f.frame_id, last_id);
    last_id = f.frame_id;
  }
  EXPECT_EQ(pairs, 20);
  GigeStats s = src.stats();
  EXPECT_GE(s.triggers, 20u);
  // Loopback drops a stream packet now and then on a loaded machine: 3
  // incomplete images beside 20 pairs in the AddressSanitizer build with
  // other tests running, and up to 8 with three busy threads beside the
  // fake cameras' on two cores. Each was dropped and counted, never paired
  // (every pair above is whole). More than one in four in these 20 pairs
  // and again in the next 20 would be the driver's: a starved fake camera
  // recovers when the load moves on, a driver that loses packets does not.
  if (s.left.incomplete + s.right.incomplete > s.triggers / 4) {
    const GigeStats before = s;
    int more = 0;
    const auto until = std::chrono::steady_clock::now() + 5s;
    while (more < 20 && std::chrono::steady_clock::now() < until) {
      if (src.read(f, 200ms) == ReadStatus::ok) ++more;
    }
    s = src.stats();
    EXPECT_EQ(more, 20);
    EXPECT_LE((s.left.incomplete + s.right.incomplete) - (before.left.incomplete + before.right.incomplete),
              (s.triggers - before.triggers) / 4)
        << "the first 20 pairs had " << before.left.incomplete + before.right.incomplete << " incomplete images in "
        << before.triggers << " triggers";
  }
  EXPECT_EQ(s.left.losses + s.right.losses, 0u);
  src.stop();
}

TEST(GigeSource, AWrongSerialIsNeverUsed) {
  auto left = fake("127.0.0.1", "CAM-L");
  auto right = fake("127.0.0.2", "CAM-R");
  GigeSourceConfig cfg = config();
  cfg.right.serial = "CAM-X";
  GigeSource src(cfg);
  const SourceStatus st = src.open();
  ASSERT_FALSE(st.ok);
  EXPECT_NE(st.error.find("right camera (127.0.0.2, serial CAM-X)"), std::string::npos) << st.error;
  EXPECT_NE(st.error.find("answers with serial number CAM-R, not the configured CAM-X"), std::string::npos) << st.error;
  ASSERT_TRUE(src.start().ok);
  // The left camera's images come, flagged as single; the right one never.
  const int singles = read_until(src, 5, 3s, [](const StereoFrame& f) {
    EXPECT_TRUE(f.left_ok);
    EXPECT_FALSE(f.right_ok);
    EXPECT_EQ(f.cameras->right.serial, "");
    EXPECT_EQ(cv::countNonZero(f.right), 0);
    return f.left_ok && !f.right_ok;
  });
  EXPECT_EQ(singles, 5);
  const GigeStats s = src.stats();
  EXPECT_FALSE(s.right.up);
  EXPECT_NE(s.right.error.find("not the configured CAM-X"), std::string::npos) << s.right.error;
  EXPECT_EQ(s.pairs, 0u);
}

TEST(GigeSource, ImagesFurtherApartThanTheMaxSkewAreDroppedAndCounted) {
  auto left = fake("127.0.0.1", "CAM-L");
  Pattern late;
  // The right camera's clock is 200 ms late: at 2.5 Hz every right image is
  // 200 ms from the left images before and after it, far beyond the 10 ms
  // skew even when a loaded machine stalls one fake camera's thread by a
  // hundred ms or more (seen at 5 Hz and a 100 ms offset: one false pair).
  late.stamp_offset_ns = 200'000'000;
  auto right = fake("127.0.0.2", "CAM-R", late);
  GigeSourceConfig cfg = config();
  cfg.trigger_rate_hz = 2.5;
  cfg.lost_after = 1500ms;  // 3.75 trigger periods
  GigeSource src(cfg);
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  const auto end = std::chrono::steady_clock::now() + 4000ms;  // 10 triggers
  int frames = 0;
  while (std::chrono::steady_clock::now() < end) frames += src.read(f, 100ms) == ReadStatus::ok;
  EXPECT_EQ(frames, 0);
  const GigeStats s = src.stats();
  EXPECT_EQ(s.pairs, 0u);
  EXPECT_GE(s.skew_dropped, 8u);
  EXPECT_GE(s.left.images, 8u);
  EXPECT_GE(s.right.images, 8u);
  // Both cameras deliver: neither is lost for want of a partner.
  EXPECT_EQ(s.left.losses + s.right.losses, 0u);
}

TEST(GigeSource, LostPacketsDropTheImageAndNeverMakeAWrongPair) {
  auto left = fake("127.0.0.1", "CAM-L");
  auto right = fake("127.0.0.2", "CAM-R");
  // About 210 packets an image at 1500 bytes: two thirds of the right images
  // miss one. (A loaded 2-core machine can also drop a burst on the loopback
  // socket, into both cameras alike: once 8 of each in 30 pairs, when a third
  // of the right images were damaged on purpose. Two thirds keep the right
  // camera's count well clear of that.)
  right->set_lost_packet_ratio(0.005);
  GigeSourceConfig cfg = config();
  cfg.lost_after = 2000ms;  // a run of incomplete images is not a lost camera here
  GigeSource src(cfg);
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  const int pairs = read_until(src, 20, 8s, [](const StereoFrame& f) {
    if (!(f.left_ok && f.right_ok)) return false;
    expect_one_instant(f, 10'000'000);
    return true;
  });
  EXPECT_EQ(pairs, 20);
  const GigeStats s = src.stats();
  // The right camera's dropped packets show as its incomplete images. (The
  // left one's count is not asserted zero: a loaded 2-core machine can drop
  // a burst on the loopback socket too; those are as unpaired as these.)
  EXPECT_GT(s.right.incomplete, 0u);
  EXPECT_GT(s.right.incomplete, s.left.incomplete);
  EXPECT_NE(s.right.error.find("missing packets"), std::string::npos) << s.right.error;
  EXPECT_GT(s.skew_dropped, 0u);  // the left images whose right partner was incomplete
}

TEST(GigeSource, LosingOneCameraFlagsItAndItComesBackSetAgainAfterAPowerCycle) {
  auto left = fake("127.0.0.1", "CAM-L");
  auto right = fake("127.0.0.2", "CAM-R");
  GigeSource src(config());
  ASSERT_TRUE(src.open().ok);
  ASSERT_TRUE(src.start().ok);
  ASSERT_EQ(read_until(src, 5, 3s, [](const StereoFrame& f) { return f.left_ok && f.right_ok; }), 5);

  right.reset();  // unplugged
  EXPECT_EQ(read_until(src, 5, 6s, [](const StereoFrame& f) { return f.left_ok && !f.right_ok; }), 5);
  GigeStats s = src.stats();
  EXPECT_FALSE(s.right.up);
  EXPECT_TRUE(s.left.up);
  EXPECT_EQ(s.right.losses, 1u);
  EXPECT_EQ(s.left.losses, 0u);
  EXPECT_FALSE(s.right.error.empty());

  // Back from a power cycle: full-sensor ROI, free-running, default exposure.
  right = fake("127.0.0.2", "CAM-R");
  ASSERT_EQ(right->register_value(ARV_FAKE_CAMERA_REGISTER_WIDTH), static_cast<std::uint32_t>(kSensorW));
  ASSERT_EQ(right->register_value(ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE), 0u);
  EXPECT_EQ(read_until(src, 5, 10s,
                       [](const StereoFrame& f) {
                         if (!(f.left_ok && f.right_ok)) return false;
                         EXPECT_EQ(f.right.cols, 640);
                         expect_one_instant(f, 10'000'000);
                         EXPECT_EQ(f.right.at<std::uint8_t>(0, 10), 50);
                         return true;
                       }),
            5);
  s = src.stats();
  EXPECT_TRUE(s.right.up);
  // At least the one reconnect after the power cycle. On a loaded machine
  // the first images after it can miss packets long enough to count as a
  // second loss; each loss must then have been followed by its reconnect.
  EXPECT_GE(s.right.reconnects, 1u);
  EXPECT_EQ(s.right.reconnects, s.right.losses);
  EXPECT_EQ(right->register_value(ARV_FAKE_CAMERA_REGISTER_WIDTH), 640u);
  EXPECT_EQ(right->register_value(ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE), 1u);
  EXPECT_EQ(right->register_value(ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US), 5000u);
}

TEST(GigeSource, BothCamerasGoneIsATimeoutNamingBoth) {
  GigeSourceConfig cfg = config();
  GigeSource src(cfg);
  const auto t0 = std::chrono::steady_clock::now();
  const SourceStatus st = src.open();
  // Not Aravis' seconds of control timeouts per camera: a GVCP probe first.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  ASSERT_FALSE(st.ok);
  EXPECT_NE(st.error.find("left camera (127.0.0.1, serial CAM-L): no GigE Vision camera answers (no GVCP reply"),
            std::string::npos)
      << st.error;
  EXPECT_NE(st.error.find("right camera (127.0.0.2, serial CAM-R)"), std::string::npos) << st.error;
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  EXPECT_EQ(src.read(f, 300ms), ReadStatus::timeout);
  EXPECT_NE(src.last_error().find("no GVCP reply"), std::string::npos) << src.last_error();
}

TEST(GigeSource, ARefusedFeatureIsNamed) {
  auto left = fake("127.0.0.1", "CAM-L");
  auto right = fake("127.0.0.2", "CAM-R");
  {
    // The fake camera's only input line is Line0.
    GigeSourceConfig cfg = config();
    cfg.trigger = GigeSourceConfig::Trigger::line;
    GigeSource src(cfg);
    const SourceStatus st = src.open();
    ASSERT_FALSE(st.ok);
    EXPECT_NE(st.error.find("refuses TriggerSource Line1 (it offers: Line0, Software)"), std::string::npos) << st.error;
  }
  {
    GigeSourceConfig cfg = config();
    cfg.exposure_us = 5;  // the camera's exposure starts at 10 us
    cfg.exposure_min_us = 1;
    GigeSource src(cfg);
    const SourceStatus st = src.open();
    ASSERT_FALSE(st.ok);
    EXPECT_NE(st.error.find("exposure_us 5 is outside the camera's range 10..1e+07"), std::string::npos) << st.error;
  }
  {
    GigeSourceConfig cfg = config();
    cfg.width = 1280;  // with offset_x 32, past the 1280 px sensor's edge
    GigeSource src(cfg);
    const SourceStatus st = src.open();
    ASSERT_FALSE(st.ok);
    EXPECT_NE(st.error.find("ROI"), std::string::npos) << st.error;
    EXPECT_NE(st.error.find("1280x480+32+16"), std::string::npos) << st.error;
  }
}

TEST(GigeSource, APacketSizeAboveTheMtuIsRefused) {
  ASSERT_EQ(std::system("ip link set lo mtu 1500"), 0);
  auto left = fake("127.0.0.1", "CAM-L");
  auto right = fake("127.0.0.2", "CAM-R");
  GigeSourceConfig cfg = config();
  cfg.packet_size = 9000;
  GigeSource src(cfg);
  const SourceStatus st = src.open();
  ASSERT_FALSE(st.ok);
  EXPECT_NE(st.error.find("packet_size 9000 exceeds the MTU 1500 of lo, the interface towards the camera"),
            std::string::npos)
      << st.error;
  cfg.packet_size = 1500;
  GigeSource ok(cfg);
  EXPECT_TRUE(ok.open().ok);
}

TEST(GigeConfig, ParsesTheSectionAndNamesTheBadKey) {
  const auto r = tdh::config::YamlReader::load_string(R"(
camera:
  source: gige
  reopen_interval_s: 0.5
  gige:
    left: {address: 127.0.0.1, serial: TDHSIM-L}
    right: {serial: TDHSIM-R}
    width: 1280
    height: 960
    packet_size: 9000
    exposure_us: 2000
    exposure_limits_us: [100, 8000]
    trigger: line
    trigger_line: Line2
    trigger_rate_hz: 15
    max_skew_ms: 1.5
    clock: camera
)",
                                                      "vision.yaml");
  const CameraConfig c = parse_camera_config(r.child("camera"));
  EXPECT_EQ(c.kind, CameraConfig::Kind::gige);
  EXPECT_EQ(c.gige.left.address, "127.0.0.1");
  EXPECT_EQ(c.gige.right.address, "");
  EXPECT_EQ(c.gige.right.serial, "TDHSIM-R");
  EXPECT_EQ(c.gige.width, 1280);
  EXPECT_EQ(c.gige.packet_size, 9000);
  EXPECT_EQ(c.gige.trigger, GigeSourceConfig::Trigger::line);
  EXPECT_EQ(c.gige.trigger_line, "Line2");
  EXPECT_DOUBLE_EQ(c.gige.trigger_rate_hz, 15.0);
  EXPECT_EQ(c.gige.max_skew, std::chrono::microseconds(1500));
  EXPECT_EQ(c.gige.clock, GigeSourceConfig::Clock::camera);
  EXPECT_EQ(c.gige.reconnect_interval, 500ms);

  auto error_of = [](const std::string& gige) {
    try {
      const auto b = tdh::config::YamlReader::load_string("camera:\n  source: gige\n  gige:\n" + gige, "v.yaml");
      parse_camera_config(b.child("camera"));
    } catch (const tdh::config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of("    left: {address: 127.0.0.1}\n    right: {address: 127.0.0.2}\n    exposure_us: 9000\n"
                     "    exposure_limits_us: [100, 8000]\n")
                .find("camera.gige.exposure_us"),
            std::string::npos);
  EXPECT_NE(error_of("    left: {address: 127.0.0.1}\n    right: {address: 127.0.0.1}\n").find("camera.gige.right.address"),
            std::string::npos);
  EXPECT_NE(error_of("    left: {address: 10.0.0.300}\n    right: {address: 127.0.0.2}\n").find("camera.gige.left.address"),
            std::string::npos);
  EXPECT_NE(error_of("    left: {}\n    right: {address: 127.0.0.2}\n").find("camera.gige.left"), std::string::npos);
  EXPECT_NE(error_of("    left: {address: 127.0.0.1}\n    right: {address: 127.0.0.2}\n    packet_sise: 1500\n")
                .find("packet_sise"),
            std::string::npos);
  EXPECT_NE(error_of("    left: {address: 127.0.0.1}\n    right: {address: 127.0.0.2}\n    packet_size: 20000\n")
                .find("camera.gige.packet_size"),
            std::string::npos);
  const auto missing = tdh::config::YamlReader::load_string("camera:\n  source: gige\n", "v.yaml");
  EXPECT_THROW(parse_camera_config(missing.child("camera")), tdh::config::ConfigError);
}


TEST(GigeSource, OpensBothBySerialNumberThroughDiscovery) {
  // No address: Aravis' discovery on this namespace's interfaces (only its
  // loopback, holding 127.0.0.1 and 127.0.0.2) finds each camera by serial.
  // The left camera on the second address: found by its serial, not by where it is.
  auto left = fake("127.0.0.2", "CAM-L");
  auto right = fake("127.0.0.1", "CAM-R");
  GigeSourceConfig cfg = config();
  cfg.left = {"", "CAM-L"};
  cfg.right = {"", "CAM-R"};
  GigeSource src(cfg);
  const SourceStatus st = src.open();
  ASSERT_TRUE(st.ok) << st.error;
  EXPECT_EQ(left->register_value(ARV_FAKE_CAMERA_REGISTER_WIDTH), 640u);
  EXPECT_EQ(right->register_value(ARV_FAKE_CAMERA_REGISTER_WIDTH), 640u);
  ASSERT_TRUE(src.start().ok);
  EXPECT_EQ(read_until(src, 5, 5s,
                       [](const StereoFrame& f) {
                         return f.left_ok && f.right_ok && f.cameras && f.cameras->left.serial == "CAM-L" &&
                                f.cameras->right.serial == "CAM-R";
                       }),
            5);
  src.stop();
  // A serial no camera has: named, and nothing opened.
  cfg.right = {"", "CAM-NONE"};
  GigeSource missing(cfg);
  const SourceStatus m = missing.open();
  ASSERT_FALSE(m.ok);
  EXPECT_NE(m.error.find("right camera (serial CAM-NONE): no camera with serial number CAM-NONE answers the "
                         "discovery on the box's interfaces (found: "),
            std::string::npos)
      << m.error;
  EXPECT_NE(m.error.find("CAM-R at 127.0.0.1"), std::string::npos) << m.error;
}

// The auto-exposure closed through the cameras: the simulator's pair renders
// the default world with a pipe hanging in the workspace, its pixels scaled
// by the ExposureTime and Gain the box set (sim_plc/feed GigeStereoFeed);
// the controller (AutoExposure) reads the images' levels and sets both
// cameras through the driver. From too dark and from too bright the levels
// reach the target and the pipe is found where it hangs.
struct ExposureRun {
  int changes = 0;
  double seconds = -1.0;  // to on-target; -1: never
  double level_dn = 0.0;
  ExposureSetting final_setting;
  bool found_at_start = false, found_at_end = false;
  double grab_error_m = 1e9;
};

ExposureRun run_auto_exposure(double start_exposure_us) {
  namespace sim = tdh::sim;
  const sim::World world = sim::default_world();
  sim::RenderOptions render;
  tdh::sim::feed::GigeStereoFeedConfig fc;
  fc.left_serial = "CAM-L";
  fc.right_serial = "CAM-R";
  sim::feed::GigeStereoFeed feed(world, render, 7, fc);
  sim::WorldState state;
  sim::PipeState pipe;
  const tdh::vision::Vec3 grab(0.1, 1.75, 0.0);
  pipe.segment.axis_dir = tdh::vision::Vec3::UnitZ();
  pipe.segment.length_m = 8.0;
  pipe.segment.bottom_m = grab - 3.0 * pipe.segment.axis_dir;
  pipe.grab_point_m = grab;
  state.pipes.push_back(pipe);
  std::string err;
  EXPECT_TRUE(feed.start([&](double t) {
    sim::WorldState s = state;
    s.t_s = t;
    return std::optional<sim::WorldState>(s);
  }, &err)) << err;

  GigeSourceConfig cfg = config();
  cfg.left.serial = "CAM-L";
  cfg.right.serial = "CAM-R";
  cfg.width = world.rig.image.width;
  cfg.height = world.rig.image.height;
  cfg.offset_x = cfg.offset_y = 0;
  cfg.gain = 0.0;
  cfg.exposure_us = start_exposure_us;
  cfg.exposure_min_us = 20.0;
  cfg.exposure_max_us = 100000.0;
  cfg.trigger_rate_hz = 30.0;
  AutoExposureConfig ac;  // the shipped defaults, on
  ac.enabled = true;
  ac.min_exposure_us = 100.0;
  ac.max_exposure_us = 40000.0;
  GigeSource src(cfg);
  const SourceStatus st = src.open();
  EXPECT_TRUE(st.ok) << st.error;
  EXPECT_TRUE(src.start().ok);

  tdh::vision::StereoModel model;
  model.method = tdh::vision::ModelMethod::refined;
  model.image = world.rig.image;
  model.left = world.rig.left;
  model.right = world.rig.right;
  const tdh::vision::PipeLocator locator(model);
  auto locate = [&](const StereoFrame& f, ExposureRun& r) {
    const tdh::vision::PipeResult p = locator.locate(f.left, f.right, 0.0, 0.0);
    if (p.found()) r.grab_error_m = (p.grab_point_m - grab).norm();
    return p.found();
  };

  ExposureRun run;
  AutoExposure ae(ac, {start_exposure_us, 0.0});
  StereoFrame f;
  const auto t0 = std::chrono::steady_clock::now();
  bool first = true;
  while (std::chrono::steady_clock::now() - t0 < 8s) {
    if (src.read(f, 200ms) != ReadStatus::ok || !f.left_ok || !f.right_ok || !f.cameras) continue;
    if (first) {
      run.found_at_start = locate(f, run);
      first = false;
    }
    ExposureMeasure m;
    m.capture_time_s = static_cast<double>(f.capture_ns) * 1e-9;
    m.left = {f.cameras->left.exposure_us, f.cameras->left.gain};
    m.right = {f.cameras->right.exposure_us, f.cameras->right.gain};
    const cv::Mat* img[2] = {&f.left, &f.right};
    for (int i = 0; i < 2; ++i) {
      const tdh::vision::ExposureStats s = tdh::vision::exposure_stats(*img[i]);
      m.level_dn[i] = s.median;
      m.saturated[i] = s.saturated;
    }
    if (const auto next = ae.update(m)) {
      ++run.changes;
      const SourceStatus set = src.set_exposure(next->exposure_us, next->gain_db);
      EXPECT_TRUE(set.ok) << set.error;
    } else if (ae.holding() == "on target") {
      run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      run.level_dn = ae.last_level_dn();
      run.final_setting = ae.setting();
      run.found_at_end = locate(f, run);
      break;
    }
  }
  src.stop();
  return run;
}

TEST(GigeAutoExposure, FromTooDarkAndTooBrightTheLevelsConvergeAndThePipeIsFound) {
  for (const double start_us : {600.0, 60000.0}) {
    const ExposureRun r = run_auto_exposure(start_us);
    SCOPED_TRACE("start at " + std::to_string(start_us) + " us");
    std::printf("auto-exposure from %.0f us: %d changes, on target after %.2f s at %.0f us / %.1f dB, level %.0f DN, "
                "pipe found at start %s, at the end %s (grab error %.1f mm)\n",
                start_us, r.changes, r.seconds, r.final_setting.exposure_us, r.final_setting.gain_db, r.level_dn,
                r.found_at_start ? "yes" : "no", r.found_at_end ? "yes" : "no", r.grab_error_m * 1e3);
    ASSERT_GE(r.seconds, 0.0) << "never on target";
    EXPECT_GT(r.changes, 0);
    EXPECT_NEAR(r.level_dn, AutoExposureConfig{}.target_level_dn, AutoExposureConfig{}.tolerance_dn);
    // Too dark, the pipe is lost in the noise floor; too bright, the deck
    // clips white and the dark pipe is still found there (an overexposed
    // frame is searched, issue 14): what matters is that it is found at the
    // end, at the target level.
    if (start_us < 7000.0) {
      EXPECT_FALSE(r.found_at_start);
    }
    EXPECT_TRUE(r.found_at_end);
    EXPECT_LT(r.grab_error_m, 0.01);
  }
}

}  // namespace
