#include "tdh/sim/feed/camera_feed.hpp"

#include "tdh/drivers/camera/shm_ring.hpp"
#include "tdh/drivers/clock.hpp"

#include <cerrno>
#include <cmath>
#include <ctime>
#include <stdexcept>

namespace tdh::sim::feed {

namespace {

std::int64_t now_ns() { return drivers::monotonic_ns(); }

// Sleeps until the absolute CLOCK_MONOTONIC instant t_ns (EINTR resumes the
// same deadline, so a signal does not shift the frame grid).
void sleep_until_ns(std::int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace

CameraFeed::CameraFeed(const World& world, RenderOptions options, std::string shm_name, double fps, unsigned seed,
                       int slots)
    : renderer_(world, options, seed),
      seed_(seed),
      options_(options),
      shm_name_(std::move(shm_name)),
      fps_(fps),
      slots_(slots) {
  world_ = world;
  if (!(fps_ > 0.0) || !std::isfinite(fps_)) throw std::invalid_argument("CameraFeed: fps must be > 0");
  if (slots_ < 2) throw std::invalid_argument("CameraFeed: at least 2 ring slots");
}

CameraFeed::~CameraFeed() { stop(); }

bool CameraFeed::start(StateAt state_at, std::string* error) {
  if (running_.load()) {
    if (error) *error = "camera feed " + shm_name_ + " already running";
    return false;
  }
  const auto& img = renderer_.world().rig.image;
  auto writer = std::make_unique<drivers::camera::ShmRingWriter>(shm_name_, img.width, img.height, slots_);
  if (!writer->ok()) {
    if (error) *error = writer->error();
    return false;
  }
  writer_ = std::move(writer);
  state_at_ = std::move(state_at);
  {
    std::lock_guard lock(stats_mu_);
    stats_ = {};
  }
  stop_.store(false);
  running_.store(true);
  thread_ = std::thread([this] { run(); });
  return true;
}

void CameraFeed::stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
  std::vector<std::thread> knocks;
  {
    std::lock_guard lock(knock_mu_);
    knocks.swap(knock_threads_);
  }
  for (auto& t : knocks) t.join();
  running_.store(false);
  writer_.reset();  // unlinks the segment
}

void CameraFeed::fail_camera(int camera) {
  if (camera != 0 && camera != 1) throw std::invalid_argument("CameraFeed::fail_camera: camera 0 (left) or 1 (right)");
  failed_camera_.store(camera);
}

void CameraFeed::knock(int camera, const Vec3& deg) {
  if (camera != 0 && camera != 1) throw std::invalid_argument("CameraFeed::knock: camera 0 (left) or 1 (right)");
  std::lock_guard lock(knock_mu_);
  auto& spec = camera == 0 ? world_.rig_spec.left : world_.rig_spec.right;
  spec.misalign_deg += deg;
  world_.rig = build_rig(world_.rig_spec);
  knock_threads_.emplace_back([this, w = world_] {
    auto r = std::make_unique<StereoRenderer>(w, options_, seed_);
    std::lock_guard l(knock_mu_);
    knocked_ = std::move(r);  // a later knock's renderer, built from the later world, replaces an earlier one
  });
}

void CameraFeed::apply_knock() {
  std::unique_ptr<StereoRenderer> r;
  {
    std::lock_guard lock(knock_mu_);
    r = std::move(knocked_);
  }
  if (r) renderer_ = std::move(*r);
}

CameraFeedStats CameraFeed::stats() const {
  std::lock_guard lock(stats_mu_);
  return stats_;
}

void CameraFeed::run() {
  const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / fps_));
  StereoPair pair;
  drivers::camera::StereoFrame frame;
  std::uint64_t next_id = 1;
  std::int64_t deadline = now_ns() + period_ns;
  while (!stop_.load()) {
    sleep_until_ns(deadline);
    if (stop_.load()) break;
    const std::int64_t capture_ns = now_ns();
    if (paused_.load()) {
      std::lock_guard lock(stats_mu_);
      ++stats_.paused_ticks;
    } else if (auto state = state_at_(static_cast<double>(capture_ns) * 1e-9)) {
      apply_knock();
      renderer_.render(*state, next_id, pair);
      frame.left = pair.left;
      frame.right = pair.right;
      const int failed = failed_camera_.load();
      frame.left_ok = failed != 0;
      frame.right_ok = failed != 1;
      if (failed == 0) frame.left.setTo(0);
      if (failed == 1) frame.right.setTo(0);
      frame.capture_ns = capture_ns;
      frame.frame_id = next_id;
      const bool ok = writer_->write(frame);
      const double cost_s = static_cast<double>(now_ns() - capture_ns) * 1e-9;
      std::lock_guard lock(stats_mu_);
      stats_.last_render_s = cost_s;
      stats_.max_render_s = std::max(stats_.max_render_s, cost_s);
      if (ok) {
        ++stats_.frames_written;
        stats_.last_frame_id = next_id;
        stats_.last_capture_ns = capture_ns;
        ++next_id;
      }
    } else {
      std::lock_guard lock(stats_mu_);
      ++stats_.no_state;
    }
    deadline += period_ns;
    const std::int64_t now = now_ns();
    if (now > deadline) {
      // Drop the ticks this frame overran and keep the grid.
      const std::int64_t missed = (now - deadline) / period_ns + 1;
      deadline += missed * period_ns;
      std::lock_guard lock(stats_mu_);
      stats_.overruns += static_cast<std::uint64_t>(missed);
    }
  }
}

}  // namespace tdh::sim::feed
