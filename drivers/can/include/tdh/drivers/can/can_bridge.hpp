#pragma once
// Moves the register image over CAN by the contract's CAN map: the
// publisher half sends every tx frame at its period and at once when one of
// its send_on_change entries changes (a new result); the receiver half
// decodes rx frames and writes them into the holding block through
// RegisterImage::write_frame's validation, the same path a Modbus write takes.
// So the handshake and the rest of the box do not care which fieldbus
// carried a value. The caller owns the thread: call step() in a loop or run().
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/can_map.hpp"
#include "tdh/plc/register_image.hpp"

#include <chrono>
#include <cstdint>
#include <memory>
#include <stop_token>
#include <string>
#include <vector>

namespace tdh::drivers::can {

struct CanBridgeStats {
  std::uint64_t tx_periodic = 0;
  std::uint64_t tx_on_change = 0;
  std::uint64_t tx_failed = 0;    // dropped by the link (queue full, link down)
  std::uint64_t rx_accepted = 0;  // rx frames written into the image
  std::uint64_t rx_refused = 0;   // refused by the image's validation or a short DLC
  std::uint64_t rx_ignored = 0;   // IDs that are not rx frames of the map
  std::string last_refusal;       // "frame 'plc_encoder': encoder_theta1 out_of_range"
};

// Socket options for the bridge: receive filters on the map's rx IDs only.
SocketCanOptions bridge_socket_options(const plc::CanMap& map, const std::string& iface);

class CanBridge {
 public:
  using Clock = std::chrono::steady_clock;

  CanBridge(std::shared_ptr<const plc::CanMap> map, plc::RegisterImage& image, CanLink& link);

  // Sends the frames that are due; returns how many were sent.
  int poll_tx(Clock::time_point now);
  // Drains received frames into the image; returns how many were accepted.
  int poll_rx(Clock::time_point now);
  void step(Clock::time_point now) {
    poll_rx(now);
    poll_tx(now);
  }
  // Earliest time a periodic frame is due.
  Clock::time_point next_deadline() const;
  // Loops until stop is requested: waits for input until the next deadline
  // (at most max_wait, so on-change frames go out within it).
  void run(std::stop_token stop, std::chrono::milliseconds max_wait = std::chrono::milliseconds{5});

  // Plain counters: read them on the bridge's thread or after run() returned.
  const CanBridgeStats& stats() const { return stats_; }
  const CanLink& link() const { return link_; }

 private:
  struct TxState {
    const plc::CanFrameDef* frame = nullptr;
    Clock::time_point next_due{};
    std::vector<std::uint32_t> last_trigger_codes;
    bool started = false;
  };
  bool send(const plc::CanFrameDef& f, const plc::BlockSnapshot& input, Clock::time_point now);

  std::shared_ptr<const plc::CanMap> map_;
  plc::RegisterImage& image_;
  CanLink& link_;
  std::vector<TxState> tx_;
  CanBridgeStats stats_;
};

// Kernel receive time (CLOCK_REALTIME ns) converted to the steady clock of
// the register image, given a pair of readings of both clocks taken now.
std::int64_t kernel_time_to_steady_ns(std::int64_t kernel_realtime_ns, std::int64_t realtime_now_ns,
                                      std::int64_t steady_now_ns);

}  // namespace tdh::drivers::can
