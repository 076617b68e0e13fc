#pragma once
// Two GigE Vision cameras through Aravis (libaravis 0.8) as one stereo
// source: what an integrator fits today in place of the thesis' analog NTSC
// pair and frame grabber (thesis 1.4).
//
// Opening: each camera by IP address (GVCP straight to it, no discovery
// broadcast) or by serial number (Aravis' discovery on the box's interfaces);
// the serial number read from the opened device must be the configured one,
// so a camera swapped on site or a second device answering on the address is
// never used silently. Settings (ROI, Mono8, packet size, inter-packet delay,
// exposure, gain, trigger) are written and read back each time a camera is
// opened, so a camera back from a power cycle with its defaults is set again
// before any of its images is used. A packet size above the MTU of the
// interface towards the camera is refused at open: such packets never arrive.
//
// Trigger: software (the source triggers both cameras back to back at
// trigger_rate_hz), a hardware line (a PLC or DAQ output wired to both
// cameras' trigger input at trigger_rate_hz) or free-running.
//
// Pairing: by camera timestamp. A pair whose timestamps differ by more than
// max_skew is not a pair: the older image is dropped and counted. An image
// with missing packets (the stream has no resend here) is dropped and counted,
// never paired.
//
// Loss: each camera on its own. A camera with no complete image for
// lost_after (or whose control channel Aravis reports lost) is closed and
// reopened in the background every reconnect_interval; meanwhile the pairs
// carry the other camera's image and a black one, flagged (left_ok /
// right_ok), so the box reports which camera is lost. With both down, read()
// times out.
#include "tdh/drivers/camera/auto_exposure.hpp"
#include "tdh/drivers/camera/frame_source.hpp"

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace tdh::drivers::camera {

struct GigeCameraId {
  std::string address;  // IPv4 address, or empty to open by serial
  std::string serial;   // expected serial number (required with no address)
};

struct GigeSourceConfig {
  enum class Trigger { software, line, free_run };
  // How a camera timestamp becomes a CLOCK_MONOTONIC capture time:
  // monotonic: the cameras' clock is the box's CLOCK_MONOTONIC (the simulator);
  // camera: a free clock per camera, mapped by the smallest receive-minus-stamp
  //         offset of recent images (the transfer time is then in the latency).
  enum class Clock { monotonic, camera };

  GigeCameraId left, right;
  int width = 640, height = 480, offset_x = 0, offset_y = 0;
  int packet_size = 1500;            // bytes, GevSCPSPacketSize
  std::int64_t packet_delay_ns = 0;  // inter-packet delay (GevSCPD); 0 leaves it
  double exposure_us = 10000.0;
  double exposure_min_us = 20.0, exposure_max_us = 30000.0;
  double gain = 0.0;
  double gain_min = 0.0, gain_max = 10.0;
  Trigger trigger = Trigger::software;
  std::string trigger_line = "Line1";
  double trigger_rate_hz = 30.0;
  std::chrono::nanoseconds max_skew{std::chrono::milliseconds(2)};
  std::chrono::milliseconds lost_after{1000};
  std::chrono::milliseconds reconnect_interval{1000};
  Clock clock = Clock::monotonic;
  int stream_buffers = 8;
  // The box's auto-exposure of the pair (run by the service on its frames).
  AutoExposureConfig auto_exposure;
};

enum class Side : std::uint8_t { left = 0, right = 1 };
const char* to_string(Side s);

struct GigeCameraStats {
  bool up = false;
  std::string serial, firmware;
  std::string error;              // why it is down (or the last image problem)
  std::uint64_t triggers = 0;     // software triggers it acknowledged
  std::uint64_t images = 0;       // complete images received
  std::uint64_t incomplete = 0;   // images with missing packets or another failed status, dropped
  std::uint64_t wrong_format = 0; // images not of the configured size / Mono8, dropped
  std::uint64_t losses = 0;       // times it went down
  std::uint64_t reconnects = 0;   // times it came back
};

struct GigeStats {
  GigeCameraStats left, right;
  std::uint64_t pairs = 0;         // pairs returned by read()
  std::uint64_t skew_dropped = 0;  // images dropped: no partner within max_skew
  std::uint64_t single = 0;        // frames returned with one camera down
  std::uint64_t triggers = 0;      // software triggers both cameras acknowledged (the fewer of the two)
  std::int64_t last_skew_ns = 0;   // right minus left, of the last pair
};

class GigeSource : public FrameSource {
 public:
  explicit GigeSource(GigeSourceConfig cfg);
  ~GigeSource() override;
  GigeSource(const GigeSource&) = delete;
  GigeSource& operator=(const GigeSource&) = delete;

  std::string describe() const override;
  // Opens and configures both cameras (blocking, up to Aravis' control
  // timeouts). Fails naming the camera and the reason when either could not
  // be opened; the source is usable all the same: start() keeps reopening
  // the missing camera in the background.
  SourceStatus open() override;
  SourceStatus start() override;
  ReadStatus read(StereoFrame& out, std::chrono::milliseconds timeout) override;
  void stop() override;
  std::string last_error() const override;
  // Both cameras, within exposure_min_us..exposure_max_us and
  // gain_min..gain_max (else refused, naming the value): stored at once and
  // written to each camera by its supervisor thread, and to a camera that
  // reopens. The images taken after the write carry the new values.
  SourceStatus set_exposure(double exposure_us, double gain) override;

  GigeStats stats() const;

 private:
  struct Camera;
  struct Image {
    cv::Mat pixels;
    std::uint64_t stamp_ns = 0;    // camera timestamp
    std::int64_t capture_ns = 0;   // on CLOCK_MONOTONIC
    std::uint64_t frame_id = 0;
    double exposure_us = 0.0, gain = 0.0;  // the camera's settings when it took it
  };

  SourceStatus open_camera(Camera& c);
  // lost: counted as a loss and logged; otherwise a plain close (stop()).
  void close_camera(Camera& c, const std::string& why, bool lost);
  void drain(Camera& c, std::int64_t now_ns, std::deque<Image>& pending);
  void supervise_camera(Camera& c);
  void trigger_camera(Camera& c);
  void notify();
  // Writes the wanted exposure and gain to an open camera (supervisor thread).
  void apply_exposure(Camera& c);

  GigeSourceConfig cfg_;
  std::array<std::unique_ptr<Camera>, 2> cams_;
  std::atomic<bool> running_{false};
  std::thread supervisor_, trigger_;
  std::mutex wake_mu_;
  std::condition_variable wake_;
  std::uint64_t wake_seq_ = 0;
  mutable std::mutex stats_mu_;
  GigeStats stats_;
  std::function<void()> wake_fn_{[this] { notify(); }};  // the streams' callback
  std::array<std::deque<Image>, 2> pending_;  // complete images not yet paired (read()'s thread)
  std::uint64_t next_id_ = 1;
  std::int64_t started_ns_ = 0;
  std::int64_t skew_logged_ns_ = 0;  // the journal's last line about unpaired images
  std::string error_;
  mutable std::mutex exposure_mu_;  // the wanted settings below
  double exposure_us_ = 0.0, gain_ = 0.0;
  std::uint64_t exposure_gen_ = 0;  // incremented by each set_exposure()
};

}  // namespace tdh::drivers::camera
