#include "tdh/sim/camera_feed.hpp"

#include "tdh/drivers/camera/shm_ring.hpp"

#include <chrono>

namespace tdh::sim {

CameraFeed::CameraFeed(const World& world, RenderOptions options, unsigned seed) : renderer_(world, options, seed) {}

CameraFeed::~CameraFeed() { stop(); }

bool CameraFeed::start(StateProvider provider, const std::string& shm_name, double fps) {
  stop();
  if (!(fps > 0.0 && fps <= 1000.0)) {
    error_ = "camera feed: fps must be in (0, 1000]";
    return false;
  }
  const vision::ImageSize& size = renderer_.world().rig.image;
  ring_ = std::make_unique<drivers::camera::ShmRingWriter>(shm_name, size.width, size.height, 4);
  if (!ring_->ok()) {
    error_ = ring_->error();
    ring_.reset();
    return false;
  }
  running_ = true;
  thread_ = std::thread([this, p = std::move(provider), fps] { run(p, fps); });
  return true;
}

void CameraFeed::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
  ring_.reset();
}

void CameraFeed::run(StateProvider provider, double fps) {
  using clock = std::chrono::steady_clock;  // CLOCK_MONOTONIC on Linux, like monotonic_now_s()
  const auto period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / fps));
  auto next = clock::now();
  std::uint64_t id = 0;
  StereoPair pair;
  while (running_) {
    next += period;
    const double t = monotonic_now_s();
    std::optional<WorldState> state = provider(t);
    if (state) {
      const auto t0 = clock::now();
      renderer_.render(*state, id, pair);
      last_render_ms_ = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
      drivers::camera::StereoFrame f;
      f.left = pair.left;
      f.right = pair.right;
      f.frame_id = id++;
      f.capture_ns = static_cast<std::int64_t>(t * 1e9);
      f.joints = drivers::camera::JointSample{state->true_joints.theta1_rad, state->true_joints.d2_m,
                                              state->true_joints.theta3_rad};
      if (ring_->write(f)) ++published_;
    } else {
      ++no_state_;
    }
    // A late tick is not made up for: the next frame keeps the rate, not the backlog.
    if (next < clock::now()) next = clock::now();
    std::this_thread::sleep_until(next);
  }
}

}  // namespace tdh::sim
