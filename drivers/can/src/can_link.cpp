#include "tdh/drivers/can/can_link.hpp"

#include <cstring>

namespace tdh::drivers::can {

CanLink::CanLink(SocketCanOptions opts, std::chrono::milliseconds retry_period)
    : opts_(std::move(opts)), retry_period_(retry_period) {}

bool CanLink::ensure_open(Clock::time_point now) {
  if (sock_) return true;
  if (last_attempt_ && now - *last_attempt_ < retry_period_) return false;
  last_attempt_ = now;
  std::string err;
  std::optional<SocketCan> s = SocketCan::open(opts_, &err);
  if (!s) {
    last_error_ = err;
    return false;
  }
  // A socket binds to a down interface without complaint; holding it would
  // only turn every send into ENETDOWN, so wait until the interface is up.
  if (!s->interface_up()) {
    last_error_ = "CAN interface '" + opts_.iface + "' is down";
    return false;
  }
  if (ever_open_) ++stats_.reopens;
  ever_open_ = true;
  bus_state_ = BusState::error_active;
  sock_ = std::move(s);
  return true;
}

void CanLink::lose(const char* what) {
  last_error_ = std::string(what) + " on '" + opts_.iface + "': " + std::strerror(sock_->last_errno());
  sock_.reset();
  ++stats_.link_losses;
}

IoStatus CanLink::send(const CanFrame& frame, Clock::time_point now) {
  if (!ensure_open(now)) {
    ++stats_.tx_dropped_link_down;
    return IoStatus::link_down;
  }
  const IoStatus st = sock_->send(frame);
  switch (st) {
    case IoStatus::ok: ++stats_.tx_frames; break;
    case IoStatus::would_block:
    case IoStatus::queue_full: ++stats_.tx_dropped_queue_full; break;
    case IoStatus::link_down:
      ++stats_.tx_dropped_link_down;
      lose("send");
      break;
    case IoStatus::error: ++stats_.io_errors; break;
  }
  return st;
}

void CanLink::note_error_frame(const CanErrorFrame& e) {
  ++stats_.rx_error_frames;
  if (e.state) bus_state_ = *e.state;
}

IoStatus CanLink::receive(Received& out, Clock::time_point now) {
  if (!ensure_open(now)) return IoStatus::link_down;
  const IoStatus st = sock_->receive(out);
  switch (st) {
    case IoStatus::ok:
      if (out.is_error) {
        note_error_frame(out.error);
      } else {
        ++stats_.rx_frames;
      }
      break;
    case IoStatus::link_down: lose("receive"); break;
    case IoStatus::error: ++stats_.io_errors; break;
    case IoStatus::would_block:
    case IoStatus::queue_full: break;
  }
  return st;
}

bool CanLink::wait_readable(std::chrono::milliseconds timeout) const {
  return sock_ && sock_->wait_readable(timeout);
}

}  // namespace tdh::drivers::can
