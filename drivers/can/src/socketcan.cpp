#include "tdh/drivers/can/socketcan.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace tdh::drivers::can {

const char* to_string(BusState s) {
  switch (s) {
    case BusState::error_active: return "error-active";
    case BusState::error_warning: return "error-warning";
    case BusState::error_passive: return "error-passive";
    case BusState::bus_off: return "bus-off";
  }
  return "?";
}

const char* to_string(IoStatus s) {
  switch (s) {
    case IoStatus::ok: return "ok";
    case IoStatus::would_block: return "would-block";
    case IoStatus::queue_full: return "queue-full";
    case IoStatus::link_down: return "link-down";
    case IoStatus::error: return "error";
  }
  return "?";
}

namespace {

bool fail(std::string* error, const std::string& what) {
  if (error) *error = what + ": " + std::strerror(errno);
  return false;
}

IoStatus classify(int err) {
  switch (err) {
    case EAGAIN: return IoStatus::would_block;
    case ENOBUFS: return IoStatus::queue_full;
    case ENETDOWN:
    case ENODEV:
    case ENXIO:
    case ENETUNREACH: return IoStatus::link_down;
    default: return IoStatus::error;
  }
}

}  // namespace

CanErrorFrame decode_error_frame(std::uint32_t can_id, const std::array<std::uint8_t, 8>& data) {
  CanErrorFrame e;
  e.error_class = can_id & CAN_ERR_MASK;
  e.tx_timeout = (e.error_class & CAN_ERR_TX_TIMEOUT) != 0;
  e.lost_arbitration = (e.error_class & CAN_ERR_LOSTARB) != 0;
  e.protocol_violation = (e.error_class & CAN_ERR_PROT) != 0;
  e.no_ack = (e.error_class & CAN_ERR_ACK) != 0;
  e.tx_error_count = data[6];
  e.rx_error_count = data[7];
  if (e.error_class & CAN_ERR_CRTL) {
    const std::uint8_t c = data[1];
    if (c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
      e.state = BusState::error_passive;
    } else if (c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) {
      e.state = BusState::error_warning;
    } else if (c & CAN_ERR_CRTL_ACTIVE) {
      e.state = BusState::error_active;
    }
  }
  // Bus-off outranks the controller bits; a restart returns the controller
  // to error-active (linux/can/error.h: CAN_ERR_RESTARTED).
  if (e.error_class & CAN_ERR_BUSOFF) e.state = BusState::bus_off;
  if (e.error_class & CAN_ERR_RESTARTED) {
    e.restarted = true;
    e.state = BusState::error_active;
  }
  return e;
}

std::optional<SocketCan> SocketCan::open(const SocketCanOptions& opts, std::string* error) {
  if (opts.iface.empty() || opts.iface.size() >= IFNAMSIZ) {
    if (error) *error = "bad CAN interface name '" + opts.iface + "'";
    return std::nullopt;
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    fail(error, "socket(PF_CAN, SOCK_RAW, CAN_RAW)");
    return std::nullopt;
  }
  SocketCan sock(fd, opts.iface);
  std::vector<can_filter> filters;
  for (const CanFilter& f : opts.filters) {
    const canid_t flag = f.extended ? CAN_EFF_FLAG : 0;
    // Matching on the EFF flag keeps 11-bit filters from passing 29-bit frames.
    filters.push_back({f.id | flag, (f.mask & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK)) | CAN_EFF_FLAG | CAN_RTR_FLAG});
  }
  if (!opts.filters.empty() &&
      ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                   static_cast<socklen_t>(filters.size() * sizeof(can_filter))) < 0) {
    fail(error, "setsockopt(CAN_RAW_FILTER)");
    return std::nullopt;
  }
  const can_err_mask_t err_mask =
      opts.receive_error_frames ? (CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL | CAN_ERR_PROT |
                                   CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED)
                                : 0;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) < 0) {
    fail(error, "setsockopt(CAN_RAW_ERR_FILTER)");
    return std::nullopt;
  }
  const int own = opts.receive_own_frames ? 1 : 0;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof(own)) < 0) {
    fail(error, "setsockopt(CAN_RAW_RECV_OWN_MSGS)");
    return std::nullopt;
  }
  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on)) < 0) {
    fail(error, "setsockopt(SO_TIMESTAMPNS)");
    return std::nullopt;
  }
  if (opts.send_buffer_bytes > 0 &&
      ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &opts.send_buffer_bytes, sizeof(opts.send_buffer_bytes)) < 0) {
    fail(error, "setsockopt(SO_SNDBUF)");
    return std::nullopt;
  }
  const unsigned ifindex = ::if_nametoindex(opts.iface.c_str());
  if (ifindex == 0) {
    fail(error, "CAN interface '" + opts.iface + "'");
    return std::nullopt;
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) < 0) {
    fail(error, "bind to '" + opts.iface + "'");
    return std::nullopt;
  }
  return sock;
}

SocketCan::SocketCan(SocketCan&& other) noexcept
    : fd_(other.fd_), last_errno_(other.last_errno_), iface_(std::move(other.iface_)) {
  other.fd_ = -1;
}

SocketCan& SocketCan::operator=(SocketCan&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    last_errno_ = other.last_errno_;
    iface_ = std::move(other.iface_);
    other.fd_ = -1;
  }
  return *this;
}

SocketCan::~SocketCan() {
  if (fd_ >= 0) ::close(fd_);
}

IoStatus SocketCan::send(const CanFrame& frame) {
  can_frame raw{};
  raw.can_id = frame.extended ? ((frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (frame.id & CAN_SFF_MASK);
  raw.len = frame.dlc > 8 ? 8 : frame.dlc;
  std::memcpy(raw.data, frame.data.data(), raw.len);
  const ssize_t n = ::send(fd_, &raw, sizeof(raw), MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof(raw))) return IoStatus::ok;
  last_errno_ = n < 0 ? errno : EMSGSIZE;
  return classify(last_errno_);
}

IoStatus SocketCan::receive(Received& out) {
  can_frame raw{};
  iovec iov{&raw, sizeof(raw)};
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = control;
  msg.msg_controllen = sizeof(control);
  const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
  if (n < 0) {
    last_errno_ = errno;
    return classify(last_errno_);
  }
  if (n != static_cast<ssize_t>(sizeof(raw))) {
    // A CAN FD frame on a socket that did not ask for them cannot happen;
    // anything shorter is a kernel/driver fault worth surfacing.
    last_errno_ = EBADMSG;
    return IoStatus::error;
  }
  out.kernel_time_ns = std::chrono::nanoseconds{0};
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
      timespec ts{};
      std::memcpy(&ts, CMSG_DATA(c), sizeof(ts));
      out.kernel_time_ns = std::chrono::seconds{ts.tv_sec} + std::chrono::nanoseconds{ts.tv_nsec};
    }
  }
  std::array<std::uint8_t, 8> data{};
  const std::uint8_t len = raw.len > 8 ? 8 : raw.len;
  std::memcpy(data.data(), raw.data, len);
  out.is_error = (raw.can_id & CAN_ERR_FLAG) != 0;
  if (out.is_error) {
    out.error = decode_error_frame(raw.can_id, data);
    out.frame = CanFrame{};
  } else {
    out.frame.extended = (raw.can_id & CAN_EFF_FLAG) != 0;
    out.frame.id = raw.can_id & (out.frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
    out.frame.dlc = len;
    out.frame.data = data;
  }
  return IoStatus::ok;
}

bool SocketCan::wait_readable(std::chrono::milliseconds timeout) const {
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, static_cast<int>(timeout.count()));
  // POLLERR counts as readable: the pending socket error (ENETDOWN) is what
  // receive() must report next.
  return r > 0 && (p.revents & (POLLIN | POLLERR)) != 0;
}

bool SocketCan::interface_up() const {
  ifreq req{};
  std::strncpy(req.ifr_name, iface_.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd_, SIOCGIFFLAGS, &req) < 0) return false;
  return (req.ifr_flags & IFF_UP) != 0;
}

}  // namespace tdh::drivers::can
