#pragma once
// A SocketCAN link that survives its interface going down and up: on
// ENETDOWN/ENODEV it drops the socket and reopens it (at most once per
// retry period) once the interface is up again. Transmit never blocks: a
// full queue or a down link drops the frame and counts it. The caller owns the
// loop and passes the time in (steady clock), as everywhere in the box.
#include "tdh/drivers/can/socketcan.hpp"

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

namespace tdh::drivers::can {

struct CanLinkStats {
  std::uint64_t tx_frames = 0;
  std::uint64_t tx_dropped_queue_full = 0;  // ENOBUFS or EAGAIN: publisher did not wait
  std::uint64_t tx_dropped_link_down = 0;
  std::uint64_t rx_frames = 0;
  std::uint64_t rx_error_frames = 0;
  std::uint64_t link_losses = 0;  // transitions from open to down
  std::uint64_t reopens = 0;      // successful opens after a loss
  std::uint64_t io_errors = 0;
};

class CanLink {
 public:
  using Clock = std::chrono::steady_clock;

  explicit CanLink(SocketCanOptions opts, std::chrono::milliseconds retry_period = std::chrono::milliseconds{200});

  // Opens now if the link is closed and the retry period has passed.
  // Returns true when the link is open afterwards.
  bool ensure_open(Clock::time_point now);

  IoStatus send(const CanFrame& frame, Clock::time_point now);
  // Non-blocking; IoStatus::ok with out filled, would_block when empty,
  // link_down while the interface is away.
  IoStatus receive(Received& out, Clock::time_point now);
  // Waits for input up to timeout (returns at once when closed).
  bool wait_readable(std::chrono::milliseconds timeout) const;

  bool is_open() const { return sock_.has_value(); }
  BusState bus_state() const { return bus_state_; }
  const CanLinkStats& stats() const { return stats_; }
  const std::string& last_error() const { return last_error_; }
  const SocketCanOptions& options() const { return opts_; }

 private:
  void lose(const char* what);
  void note_error_frame(const CanErrorFrame& e);

  SocketCanOptions opts_;
  std::chrono::milliseconds retry_period_;
  std::optional<SocketCan> sock_;
  std::optional<Clock::time_point> last_attempt_;
  bool ever_open_ = false;
  BusState bus_state_ = BusState::error_active;
  CanLinkStats stats_;
  std::string last_error_;
};

}  // namespace tdh::drivers::can
