#include "tdh/drivers/can/can_bridge.hpp"

#include <algorithm>
#include <thread>

namespace tdh::drivers::can {

SocketCanOptions bridge_socket_options(const plc::CanMap& map, const std::string& iface) {
  SocketCanOptions o;
  o.iface = iface;
  for (const plc::CanFrameDef& f : map.frames()) {
    if (f.direction == plc::CanDirection::rx) {
      o.filters.push_back(CanFilter{f.id, f.extended ? 0x1FFFFFFFu : 0x7FFu, f.extended});
    }
  }
  return o;
}

std::int64_t kernel_time_to_steady_ns(std::int64_t kernel_realtime_ns, std::int64_t realtime_now_ns,
                                      std::int64_t steady_now_ns) {
  // A frame cannot arrive in the future; a clock step could make it look so.
  const std::int64_t age = std::max<std::int64_t>(0, realtime_now_ns - kernel_realtime_ns);
  return steady_now_ns - age;
}

CanBridge::CanBridge(std::shared_ptr<const plc::CanMap> map, plc::RegisterImage& image, CanLink& link)
    : map_(std::move(map)), image_(image), link_(link) {
  for (const plc::CanFrameDef& f : map_->frames()) {
    if (f.direction == plc::CanDirection::tx) tx_.push_back(TxState{&f, {}, {}, false});
  }
}

bool CanBridge::send(const plc::CanFrameDef& f, const plc::BlockSnapshot& input, Clock::time_point now) {
  const plc::CanPayload p = plc::encode_frame(f, input);
  CanFrame frame;
  frame.id = f.id;
  frame.extended = f.extended;
  frame.dlc = p.dlc;
  frame.data = p.data;
  if (link_.send(frame, now) != IoStatus::ok) {
    ++stats_.tx_failed;
    return false;
  }
  return true;
}

int CanBridge::poll_tx(Clock::time_point now) {
  const std::shared_ptr<const plc::BlockSnapshot> input = image_.input();
  int sent = 0;
  for (TxState& t : tx_) {
    const plc::CanFrameDef& f = *t.frame;
    const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(f.period_s));
    bool changed = false;
    if (!f.send_on_change.empty()) {
      t.last_trigger_codes.resize(f.send_on_change.size());
      for (std::size_t i = 0; i < f.send_on_change.size(); ++i) {
        const std::uint32_t code = input->get(f.send_on_change[i]).code;
        if (t.started && code != t.last_trigger_codes[i]) changed = true;
        t.last_trigger_codes[i] = code;
      }
    }
    if (!t.started) {
      t.started = true;
      t.next_due = now;
    }
    if (changed) {
      if (send(f, *input, now)) {
        ++stats_.tx_on_change;
        ++sent;
      }
    }
    if (now >= t.next_due) {
      if (send(f, *input, now)) {
        ++stats_.tx_periodic;
        ++sent;
      }
      // Keep the cycle on its grid (no drift); after a stall, restart it
      // from now instead of sending a burst of late frames.
      t.next_due += period;
      if (t.next_due <= now) t.next_due = now + period;
    }
  }
  return sent;
}

int CanBridge::poll_rx(Clock::time_point now) {
  int accepted = 0;
  Received r;
  for (;;) {
    const IoStatus st = link_.receive(r, now);
    if (st != IoStatus::ok) break;
    if (r.is_error) continue;  // counted and turned into bus state by the link
    const plc::CanFrameDef* f = map_->find_id(r.frame.id, r.frame.extended);
    if (f == nullptr || f->direction != plc::CanDirection::rx) {
      ++stats_.rx_ignored;
      continue;
    }
    plc::CanPayload p;
    p.dlc = r.frame.dlc;
    p.data = r.frame.data;
    const auto real_now = std::chrono::system_clock::now().time_since_epoch();
    const std::int64_t steady_now = plc::RegisterImage::now_ns();
    const std::int64_t rx_ns =
        r.kernel_time_ns.count() > 0
            ? kernel_time_to_steady_ns(r.kernel_time_ns.count(),
                                       std::chrono::duration_cast<std::chrono::nanoseconds>(real_now).count(),
                                       steady_now)
            : steady_now;
    const plc::WriteResult w = plc::write_frame(*f, p, image_, rx_ns);
    if (w.ok()) {
      ++stats_.rx_accepted;
      ++accepted;
    } else {
      ++stats_.rx_refused;
      stats_.last_refusal = "frame '" + f->name + "': " + (w.entry ? w.entry->name : std::string("payload")) + " " +
                            std::string(plc::to_string(w.codec)) + " (" + std::string(plc::to_string(w.status)) + ")";
    }
  }
  return accepted;
}

CanBridge::Clock::time_point CanBridge::next_deadline() const {
  Clock::time_point t = Clock::time_point::max();
  for (const TxState& s : tx_) t = std::min(t, s.next_due);
  return t;
}

void CanBridge::run(std::stop_token stop, std::chrono::milliseconds max_wait) {
  while (!stop.stop_requested()) {
    const Clock::time_point now = Clock::now();
    step(now);
    auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next_deadline() - Clock::now());
    wait = std::clamp(wait, std::chrono::milliseconds{0}, max_wait);
    if (link_.is_open()) {
      link_.wait_readable(wait);
    } else {
      std::this_thread::sleep_for(max_wait);
    }
  }
}

}  // namespace tdh::drivers::can
