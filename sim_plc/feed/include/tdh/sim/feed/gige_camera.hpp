#pragma once
// The simulator's cameras as real GigE Vision devices, on Aravis' public
// fake camera (arv_gv_fake_camera_new): GVCP control and GVSP streaming over
// UDP on a local address, so the box reaches them through the same Aravis
// path as a camera on the rig (drivers/camera GigeSource).
//
// GigeFakeCamera is one device whose image content comes from a callback;
// GigeStereoFeed is the simulator's pair: each image is rendered from the
// world's state at the instant the camera takes it (its trigger, or its
// free-running tick) and stamped with that CLOCK_MONOTONIC instant, so the
// box's capture-to-result latency and the motion in between are real.
//
// What the fake camera does and does not do (Aravis 0.8):
// - It polls for a software trigger at its trigger frequency (25 Hz unless
//   set): trigger_poll_hz here, 200 Hz by default, so a trigger is answered
//   within 5 ms. Both cameras poll on the same grid of the wall clock, so two
//   triggers sent together are answered at the same instant. Each poll ends
//   in a busy wait of up to a millisecond (its sleep is in whole
//   milliseconds), so 1 kHz would keep a core busy per camera.
// - It honours TriggerMode (On: software trigger; Off: free-running at
//   AcquisitionFrameRate) and offers no trigger line.
// - It never resends a lost packet; lost_packet_ratio drops packets on
//   purpose.
// - A second one on an address already taken starts without an error and
//   answers nothing: the box checks the serial number after opening.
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

namespace tdh::sim::feed {

// What the camera is asked for when it takes an image.
struct FakeImageRequest {
  int width = 0, height = 0;        // the ROI the box set
  int offset_x = 0, offset_y = 0;
  double exposure_us = 0.0;         // as the box set them
  double gain = 0.0;
  std::int64_t now_ns = 0;          // CLOCK_MONOTONIC when the camera takes it
};

// Writes width * height Mono8 pixels (row-major) and returns the instant to
// stamp the image with (CLOCK_MONOTONIC ns; now_ns when in doubt).
using FillImage = std::function<std::int64_t(const FakeImageRequest&, std::uint8_t* pixels)>;

class GigeFakeCamera {
 public:
  // address: a local IPv4 address (127.0.0.1, 127.0.0.2 in a test's network
  // namespace); the sensor is sensor_width x sensor_height, which is also the
  // ROI after power-up (the defaults the box must overwrite).
  GigeFakeCamera(const std::string& address, const std::string& serial, int sensor_width, int sensor_height,
                 FillImage fill, double trigger_poll_hz = 200.0);
  ~GigeFakeCamera();
  GigeFakeCamera(const GigeFakeCamera&) = delete;
  GigeFakeCamera& operator=(const GigeFakeCamera&) = delete;

  // false when Aravis could not start it (no interface holds the address).
  bool running() const;
  const std::string& address() const { return address_; }
  const std::string& serial() const { return serial_; }
  // Fraction of GVSP packets not sent (0..1).
  void set_lost_packet_ratio(double ratio);
  // A register of the device (arvfakecamera.h addresses), for tests.
  std::uint32_t register_value(std::uint32_t address) const;
  std::uint64_t images() const { return images_.load(); }

  // The fake camera's callback; public for the C trampoline only.
  void fill(void* arv_buffer, std::uint32_t exposure_us, std::uint32_t gain);

 private:
  std::string address_, serial_;
  FillImage fill_;
  void* gv_ = nullptr;  // ArvGvFakeCamera*
  std::atomic<std::uint64_t> images_{0};
};

struct GigeStereoFeedConfig {
  std::string left_address = "127.0.0.1", right_address = "127.0.0.2";
  std::string left_serial = "TDHSIM-L", right_serial = "TDHSIM-R";
  double trigger_poll_hz = 200.0;
  // Two images taken closer than this are of the same instant of the world
  // (both cameras triggered together, or on the same free-running tick).
  std::int64_t same_capture_ns = 5'000'000;
  // The exposure and gain at which the renderer's images are as rendered;
  // others scale the pixels (exposure linearly, gain in dB).
  double nominal_exposure_us = 10000.0;
};

struct GigeStereoFeedStats {
  std::uint64_t captures = 0;        // world instants rendered
  std::uint64_t images[2] = {0, 0};  // images sent per camera
  std::uint64_t no_state = 0;        // instants the world had no state for (black images)
  double max_render_s = 0.0;
};

class GigeStereoFeed {
 public:
  using StateAt = std::function<std::optional<WorldState>(double t_s)>;
  GigeStereoFeed(const World& world, RenderOptions options, unsigned seed, GigeStereoFeedConfig cfg = {});
  ~GigeStereoFeed();

  // Starts both cameras (powered up with their defaults). false with *error
  // when either does not start.
  bool start(StateAt state_at, std::string* error = nullptr);
  // Both cameras go away (unplugged); start() again is a power cycle.
  void stop();
  // One camera only: off, then on again with its defaults.
  void power(int side, bool on);
  bool running() const { return cams_[0] != nullptr || cams_[1] != nullptr; }
  GigeStereoFeedStats stats() const;
  const GigeStereoFeedConfig& config() const { return cfg_; }
  GigeFakeCamera* camera(int side) { return cams_[side].get(); }

 private:
  std::int64_t fill(int side, const FakeImageRequest& req, std::uint8_t* pixels);
  std::unique_ptr<GigeFakeCamera> make(int side);

  StereoRenderer renderer_;
  GigeStereoFeedConfig cfg_;
  StateAt state_at_;
  std::unique_ptr<GigeFakeCamera> cams_[2];
  mutable std::mutex mu_;  // the capture below and the renderer
  std::int64_t capture_ns_ = 0;
  bool have_capture_ = false;
  bool taken_[2] = {false, false};
  StereoPair pair_;
  GigeStereoFeedStats stats_;
  std::uint64_t next_id_ = 1;
};

}  // namespace tdh::sim::feed
