#pragma once
// The simulator's stereo camera: a thread that, at each frame tick, takes
// now = CLOCK_MONOTONIC, asks the world for its state at that instant,
// renders both images with the true cameras (StereoRenderer) and publishes
// the pair into the shared-memory ring (drivers/camera ShmRingWriter) with
// capture_ns = now. The vision service reads the ring with ShmSource exactly
// as it would read a camera, so the latency and the motion between capture
// and result are real (DESIGN.md section 5).
//
// Pacing uses absolute CLOCK_MONOTONIC deadlines (clock_nanosleep with
// TIMER_ABSTIME), so the render time does not accumulate into drift; a tick
// whose render ends after the next deadline is an overrun, and the ticks it
// covered are dropped rather than rendered late in a burst (a real camera
// runs at its own rate whatever the reader does).
//
// pause(true) simulates a stalled camera (no frames at all) for the
// service's watchdog tests; pause(false) resumes at the next tick.
//
// (Namespace tdh::sim::feed keeps it apart from the smaller tdh::sim::CameraFeed
// that sim_plc/render was growing at the same time; one of the two should go.)
#include "tdh/sim/stereo_renderer.hpp"
#include "tdh/sim/world.hpp"
#include "tdh/sim/world_state.hpp"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace tdh::drivers::camera {
class ShmRingWriter;
}

namespace tdh::sim::feed {

struct CameraFeedStats {
  std::uint64_t frames_written = 0;  // pairs published
  std::uint64_t overruns = 0;        // ticks missed because a frame took longer than the period
  std::uint64_t no_state = 0;        // ticks skipped: the world had no state for that instant
  std::uint64_t paused_ticks = 0;    // ticks not captured while paused (simulated stall)
  double last_render_s = 0.0;        // render + publish time of the last frame
  double max_render_s = 0.0;
  std::uint64_t last_frame_id = 0;
  std::int64_t last_capture_ns = 0;
};

class CameraFeed {
 public:
  // The state of the world at CLOCK_MONOTONIC t_s (WorldTimeline::at fits;
  // a function returning WorldState does too). nullopt: skip this tick.
  using StateAt = std::function<std::optional<WorldState>(double t_s)>;

  // shm_name: "/tdh_cam" or "tdh_cam"; fps > 0; seed: the renderer's noise seed.
  // slots: ring depth (a few frames is enough: the reader takes the newest).
  CameraFeed(const World& world, RenderOptions options, std::string shm_name, double fps, unsigned seed,
             int slots = 4);
  ~CameraFeed();
  CameraFeed(const CameraFeed&) = delete;
  CameraFeed& operator=(const CameraFeed&) = delete;

  // Creates the ring and starts the thread. false with *error when the ring
  // cannot be created or the feed is already running.
  bool start(StateAt state_at, std::string* error = nullptr);
  // Stops the thread and removes the ring (readers then report lost).
  void stop();
  bool running() const { return running_.load(); }

  // Simulated camera stall: no frames while paused.
  void pause(bool paused) { paused_.store(paused); }
  bool paused() const { return paused_.load(); }

  // Fault injection, taken by the feed thread before its next frame.
  // One camera dies (0 left, 1 right): its image in each pair is black and
  // flagged invalid, as a two-camera driver delivers it; the other camera
  // goes on. Not undone.
  void fail_camera(int camera);
  // One camera (0 left, 1 right) is knocked: turned by `deg` about its own
  // x (tilt), y (pan) and z (roll) axes on top of its misalignment, as a
  // shock turns it in its mount (thesis 1.4, 4.2.2). Knocks add up.
  void knock(int camera, const Vec3& deg);

  CameraFeedStats stats() const;
  double fps() const { return fps_; }
  const std::string& shm_name() const { return shm_name_; }

 private:
  void run();
  void apply_knock();
  StereoRenderer renderer_;
  unsigned seed_;
  RenderOptions options_;
  std::string shm_name_;
  double fps_;
  int slots_;
  StateAt state_at_;
  std::unique_ptr<drivers::camera::ShmRingWriter> writer_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_{false};
  std::atomic<bool> paused_{false};
  std::atomic<int> failed_camera_{-1};
  // A knock builds the knocked rig's renderer on a thread of its own (its
  // caches take longer than a frame period) and hands it to the feed thread,
  // which swaps it in between two frames: the frames never stop, as a real
  // camera's do not when it is knocked.
  std::mutex knock_mu_;
  World world_;                                  // the rig as knocked so far; guarded by knock_mu_
  std::unique_ptr<StereoRenderer> knocked_;      // ready to swap in; guarded by knock_mu_
  std::vector<std::thread> knock_threads_;       // joined by stop()
  mutable std::mutex stats_mu_;
  CameraFeedStats stats_;
};

}  // namespace tdh::sim::feed
