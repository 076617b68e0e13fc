// The simulator's camera feed end to end: the default world rendered into a
// real POSIX shared-memory ring and read back with the drivers' ShmSource.
#include "tdh/sim/feed/camera_feed.hpp"

#include "tdh/drivers/camera/shm_ring.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

namespace tdh::sim::feed {
namespace {

using drivers::camera::ReadStatus;
using drivers::camera::ShmSource;
using drivers::camera::ShmSourceConfig;
using drivers::camera::StereoFrame;
using namespace std::chrono_literals;

std::string unique_name(const char* tag) { return "/tdh_feed_test_" + std::string(tag) + "_" + std::to_string(getpid()); }

// A world state at t: the default pose, nothing moving (the test is about the
// transport and the clock, not the picture).
WorldState still_state(double t_s) {
  WorldState s;
  s.t_s = t_s;
  PipeState p;
  s.pipes.push_back(p);
  return s;
}

TEST(CameraFeed, FramesFromTheDefaultWorldArriveInOrderWithMonotonicCaptureTimes) {
  const World world = default_world();
  const std::string name = unique_name("order");
  CameraFeed feed(world, RenderOptions{}, name, 50.0, 7);
  std::string err;
  ASSERT_TRUE(feed.start([](double t) { return still_state(t); }, &err)) << err;

  ShmSource src(ShmSourceConfig{name, 1000ms});
  ASSERT_TRUE(src.open().ok) << src.last_error();
  ASSERT_TRUE(src.start().ok);

  std::vector<StereoFrame> got;
  const auto t_end = std::chrono::steady_clock::now() + 5s;
  while (got.size() < 6 && std::chrono::steady_clock::now() < t_end) {
    StereoFrame f;
    const ReadStatus s = src.read(f, 200ms);
    if (s == ReadStatus::ok) got.push_back(f);
  }
  feed.stop();
  ASSERT_EQ(got.size(), 6u);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].left.cols, world.rig.image.width);
    EXPECT_EQ(got[i].left.rows, world.rig.image.height);
    EXPECT_EQ(got[i].left.type(), CV_8UC1);
    EXPECT_EQ(got[i].right.size(), got[i].left.size());
    if (i > 0) {
      EXPECT_GT(got[i].capture_ns, got[i - 1].capture_ns);
      EXPECT_GT(got[i].frame_id, got[i - 1].frame_id);
    }
  }
  // A reader faster than the camera sees every frame: consecutive ids.
  // Allow one skip on a loaded 2-core CI machine, but no more.
  EXPECT_LE(got.back().frame_id - got.front().frame_id, got.size());
  // The image is a render, not a blank: the backdrop level is near 160 DN.
  const double mean = cv::mean(got.back().left)[0];
  EXPECT_GT(mean, 60.0);
  EXPECT_LT(mean, 230.0);
}

TEST(CameraFeed, RendersTheSameImageTheRendererDoesForThatFrame) {
  const World world = default_world();
  const std::string name = unique_name("same");
  const RenderOptions opts{};
  CameraFeed feed(world, opts, name, 40.0, 11);
  ASSERT_TRUE(feed.start([](double t) { return still_state(t); }));
  ShmSource src(ShmSourceConfig{name, 1000ms});
  ASSERT_TRUE(src.open().ok) << src.last_error();
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  ReadStatus s = ReadStatus::timeout;
  for (int i = 0; i < 20 && s != ReadStatus::ok; ++i) s = src.read(f, 200ms);
  feed.stop();
  ASSERT_EQ(s, ReadStatus::ok);
  // Rendering is deterministic for (seed, frame id, state); the state is
  // constant, so the published pair is byte-identical to a local render.
  const StereoRenderer r(world, opts, 11);
  const StereoPair expect = r.render(still_state(0.0), f.frame_id);
  EXPECT_EQ(cv::norm(expect.left, f.left, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(expect.right, f.right, cv::NORM_INF), 0.0);
}

TEST(CameraFeed, PauseStopsTheFramesAndTheReaderTimesOutThenFramesResume) {
  const World world = default_world();
  const std::string name = unique_name("pause");
  CameraFeed feed(world, RenderOptions{}, name, 50.0, 3);
  ASSERT_TRUE(feed.start([](double t) { return still_state(t); }));
  ShmSource src(ShmSourceConfig{name, 3000ms});
  ASSERT_TRUE(src.open().ok) << src.last_error();
  ASSERT_TRUE(src.start().ok);
  StereoFrame f;
  ReadStatus s = ReadStatus::timeout;
  for (int i = 0; i < 20 && s != ReadStatus::ok; ++i) s = src.read(f, 200ms);
  ASSERT_EQ(s, ReadStatus::ok);

  feed.pause(true);
  std::this_thread::sleep_for(100ms);  // let a frame in flight land
  while (src.read(f, 0ms) == ReadStatus::ok) {
  }
  const std::uint64_t before = feed.stats().frames_written;
  EXPECT_EQ(src.read(f, 300ms), ReadStatus::timeout);
  EXPECT_EQ(feed.stats().frames_written, before);
  EXPECT_GE(feed.stats().paused_ticks, 10u);  // 300 ms at 50 fps is 15 ticks

  feed.pause(false);
  s = ReadStatus::timeout;
  for (int i = 0; i < 20 && s != ReadStatus::ok; ++i) s = src.read(f, 200ms);
  EXPECT_EQ(s, ReadStatus::ok);
  feed.stop();
}

TEST(CameraFeed, NoWorldStateMeansNoFrameAndIsCounted) {
  const World world = default_world();
  const std::string name = unique_name("nostate");
  WorldTimeline empty;
  CameraFeed feed(world, RenderOptions{}, name, 100.0, 1);
  ASSERT_TRUE(feed.start([&empty](double t) { return empty.at(t); }));
  std::this_thread::sleep_for(200ms);
  feed.stop();
  EXPECT_EQ(feed.stats().frames_written, 0u);
  EXPECT_GE(feed.stats().no_state, 5u);
}

TEST(CameraFeed, SecondStartOnARunningFeedIsRefused) {
  const World world = default_world();
  CameraFeed feed(world, RenderOptions{}, unique_name("twice"), 30.0, 1);
  ASSERT_TRUE(feed.start([](double t) { return still_state(t); }));
  std::string err;
  EXPECT_FALSE(feed.start([](double t) { return still_state(t); }, &err));
  EXPECT_NE(err.find("already running"), std::string::npos);
  feed.stop();
}

}  // namespace
}  // namespace tdh::sim::feed
