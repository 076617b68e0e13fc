#pragma once
// SocketCAN raw socket (Linux AF_CAN/CAN_RAW): the only place the project
// makes CAN system calls. Non-blocking; every call returns a status value
// instead of throwing, so the publisher's cycle never stalls on the bus.
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tdh::drivers::can {

// One classic CAN frame (8 data bytes at most). 11-bit IDs by default;
// extended = true for 29-bit IDs.
struct CanFrame {
  std::uint32_t id = 0;
  bool extended = false;
  std::uint8_t dlc = 0;
  std::array<std::uint8_t, 8> data{};
};

// Receive filter: a frame passes when (frame.id & mask) == (id & mask).
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0x7FF;
  bool extended = false;
};

// Controller state as reported by the kernel's error frames (linux/can/error.h).
enum class BusState { error_active, error_warning, error_passive, bus_off };
const char* to_string(BusState s);

// An error frame decoded: what the controller reports, plus the state it
// implies (nullopt when the frame does not change the state).
struct CanErrorFrame {
  std::uint32_t error_class = 0;  // CAN_ERR_* bits of the frame's ID
  std::optional<BusState> state;
  bool restarted = false;
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool protocol_violation = false;
  bool no_ack = false;
  std::uint8_t tx_error_count = 0;
  std::uint8_t rx_error_count = 0;
};

enum class IoStatus {
  ok,
  would_block,  // nothing to read (receive) / socket buffer full (send)
  queue_full,   // ENOBUFS: the interface queue dropped the frame
  link_down,    // ENETDOWN / ENODEV / ENXIO: interface down or gone
  error,        // anything else; see last_errno()
};
const char* to_string(IoStatus s);

struct SocketCanOptions {
  std::string iface = "can0";
  std::vector<CanFilter> filters;  // empty: receive every data frame
  bool receive_error_frames = true;
  bool receive_own_frames = false;  // CAN_RAW_RECV_OWN_MSGS
  int send_buffer_bytes = 0;        // SO_SNDBUF; 0 keeps the kernel default
};

// What receive() got: a data frame or an error frame, with the kernel's
// receive time (SO_TIMESTAMPNS, CLOCK_REALTIME).
struct Received {
  bool is_error = false;
  CanFrame frame;
  CanErrorFrame error;
  std::chrono::nanoseconds kernel_time_ns{0};
};

class SocketCan {
 public:
  // Opens, configures and binds a raw socket to opts.iface. On failure
  // returns nullopt and fills *error with the failed call and strerror.
  static std::optional<SocketCan> open(const SocketCanOptions& opts, std::string* error);

  SocketCan(SocketCan&& other) noexcept;
  SocketCan& operator=(SocketCan&& other) noexcept;
  SocketCan(const SocketCan&) = delete;
  SocketCan& operator=(const SocketCan&) = delete;
  ~SocketCan();

  IoStatus send(const CanFrame& frame);
  IoStatus receive(Received& out);
  // Waits up to timeout for a frame (poll); true when one is readable.
  bool wait_readable(std::chrono::milliseconds timeout) const;
  // True while the bound interface has IFF_UP (SIOCGIFFLAGS).
  bool interface_up() const;

  int fd() const { return fd_; }
  int last_errno() const { return last_errno_; }
  const std::string& iface() const { return iface_; }

 private:
  SocketCan(int fd, std::string iface) : fd_(fd), iface_(std::move(iface)) {}
  int fd_ = -1;
  int last_errno_ = 0;
  std::string iface_;
};

// Decodes the payload of an error frame (ID has CAN_ERR_FLAG).
CanErrorFrame decode_error_frame(std::uint32_t can_id, const std::array<std::uint8_t, 8>& data);

}  // namespace tdh::drivers::can
