#pragma once
// Feeds the shared-memory camera ring (drivers/camera ShmRingWriter) with
// rendered pairs at the scenario's frame rate while tdh-simplc runs. On each
// tick it asks the state provider for the world at the capture instant
// (CLOCK_MONOTONIC seconds; a WorldTimeline::at fits), renders, and publishes
// the pair with that capture time. The joints written with the frame are the
// TRUE joints, for truth logs only: the vision box must use its encoders.
#include "tdh/sim/stereo_renderer.hpp"

#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>

namespace tdh::drivers::camera {
class ShmRingWriter;
}

namespace tdh::sim {

using StateProvider = std::function<std::optional<WorldState>(double t_s)>;

class CameraFeed {
 public:
  CameraFeed(const World& world, RenderOptions options = {}, unsigned seed = 1);
  ~CameraFeed();
  CameraFeed(const CameraFeed&) = delete;
  CameraFeed& operator=(const CameraFeed&) = delete;

  // Creates the ring `shm_name` and starts the render thread; false (with
  // error()) when the segment cannot be created or fps is not positive.
  bool start(StateProvider provider, const std::string& shm_name, double fps);
  void stop();

  const std::string& error() const { return error_; }
  std::uint64_t frames_published() const { return published_.load(); }
  std::uint64_t ticks_without_state() const { return no_state_.load(); }
  double last_render_ms() const { return last_render_ms_.load(); }

 private:
  void run(StateProvider provider, double fps);
  StereoRenderer renderer_;
  std::unique_ptr<drivers::camera::ShmRingWriter> ring_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> published_{0};
  std::atomic<std::uint64_t> no_state_{0};
  std::atomic<double> last_render_ms_{0.0};
  std::string error_;
};

}  // namespace tdh::sim
