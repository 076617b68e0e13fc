// The soft PLC's CAN master: SocketCAN (drivers/can CanLink) behind the
// VisionLink seam. Each exchange drains the socket into CanVisionFrames,
// decodes the scan's snapshot and sends the PLC frames that are due.
#include "tdh/drivers/can/can_bridge.hpp"
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/plc/can_map.hpp"
#include "tdh/sim/plc/can_contract_io.hpp"
#include "tdh/sim/plc/fieldbus.hpp"
#include "tdh/sim/world_state.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace tdh::sim::plc {

namespace {
namespace can = tdh::drivers::can;
using Clock = std::chrono::steady_clock;

// Receive filters on the box's frames only (the map's tx IDs).
can::SocketCanOptions plc_socket_options(const tdh::plc::CanMap& map, const std::string& iface) {
  can::SocketCanOptions o;
  o.iface = iface;
  for (const auto& f : map.frames()) {
    if (f.direction != tdh::plc::CanDirection::tx) continue;
    o.filters.push_back({f.id, f.extended ? 0x1FFFFFFFu : 0x7FFu, f.extended});
  }
  o.receive_error_frames = true;
  return o;
}

class CanVisionLink final : public VisionLink {
 public:
  CanVisionLink(const VisionUrl& url, std::shared_ptr<const ContractCodec> codec,
                std::shared_ptr<const tdh::plc::CanMap> map, LinkTimeouts t)
      : url_(url),
        t_(t),
        rx_(map, std::move(codec)),
        tx_(map),
        link_(plc_socket_options(*map, url.device),
              std::chrono::milliseconds{static_cast<long>(std::lround(t.reconnect_interval_s * 1000.0))}) {}

  bool open(std::string* error) override {
    if (!link_.ensure_open(Clock::now())) {
      *error = "cannot open CAN interface " + url_.device + ": " + link_.last_error();
      return false;
    }
    // The box is reachable when its heartbeat frame arrives.
    const double deadline_s = monotonic_now_s() + t_.connect_s;
    for (double now = monotonic_now_s(); now < deadline_s; now = monotonic_now_s()) {
      const double wait_ms = std::clamp((deadline_s - now) * 1000.0, 1.0, 50.0);
      link_.wait_readable(std::chrono::milliseconds{static_cast<long>(wait_ms)});
      drain(monotonic_now_s());
      if (rx_.fresh(rx_.heartbeat_frame().name, monotonic_now_s())) return true;
    }
    const auto& hb = rx_.heartbeat_frame();
    *error = fmt::format("no {} frame (ID 0x{:X}) from the vision box on {} within {:.1f} s; is its CAN bus enabled?",
                         hb.name, hb.id, url_.device, t_.connect_s);
    return false;
  }

  VisionInput exchange(double t_s, const PlcOutputs& out) override {
    link_.ensure_open(Clock::now());
    drain(t_s);
    VisionInput in = rx_.decode(t_s);
    if (in.link_ok) {
      ++stats_.reads_ok;
    } else {
      ++stats_.reads_failed;
      const auto age = rx_.age_s(rx_.heartbeat_frame().name, t_s);
      stats_.last_error = !link_.is_open() ? "CAN " + url_.device + " down: " + link_.last_error()
                          : age ? fmt::format("vision frames stale ({} {:.0f} ms old)", rx_.heartbeat_frame().name,
                                              *age * 1000.0)
                                : std::string("no vision frames");
    }
    if (in.link_ok != was_up_) {
      if (in.link_ok) {
        spdlog::info("vision link {}: frames fresh", url_.text);
      } else {
        spdlog::warn("vision link {}: lost ({})", url_.text, stats_.last_error);
      }
      was_up_ = in.link_ok;
    }

    frames_.clear();
    tx_.due(t_s, out, &frames_);
    for (const PlcFrame& f : frames_) {
      can::CanFrame cf;
      cf.id = f.def->id;
      cf.extended = f.def->extended;
      cf.dlc = f.payload.dlc;
      cf.data = f.payload.data;
      if (link_.send(cf, Clock::now()) != can::IoStatus::ok) ++stats_.writes_failed;
    }
    stats_.reconnects = link_.stats().reopens;
    return in;
  }

  const ExchangeStats& stats() const override { return stats_; }
  std::string describe() const override { return url_.text; }

 private:
  // Everything received since the last call, time-stamped by the kernel on
  // this process's CLOCK_MONOTONIC (the scan's clock).
  void drain(double t_s) {
    const auto rt_now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::system_clock::now().time_since_epoch())
                            .count();
    const auto steady_now =
        std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
    can::Received r;
    while (link_.receive(r, Clock::now()) == can::IoStatus::ok) {
      if (r.is_error) continue;  // counted by the link; the bus state is its business
      const double rx_s = r.kernel_time_ns.count() > 0
                              ? static_cast<double>(can::kernel_time_to_steady_ns(r.kernel_time_ns.count(), rt_now,
                                                                                   steady_now)) * 1e-9
                              : t_s;
      tdh::plc::CanPayload p;
      p.dlc = r.frame.dlc;
      p.data = r.frame.data;
      rx_.receive(r.frame.id, r.frame.extended, p, rx_s);
    }
  }

  VisionUrl url_;
  LinkTimeouts t_;
  CanVisionFrames rx_;
  CanPlcFrames tx_;
  can::CanLink link_;
  std::vector<PlcFrame> frames_;
  ExchangeStats stats_;
  bool was_up_ = true;
};
}  // namespace

std::unique_ptr<VisionLink> make_can_vision_link(const VisionUrl& url, std::shared_ptr<const ContractCodec> codec,
                                                 std::shared_ptr<const tdh::plc::CanMap> can_map, LinkTimeouts timeouts) {
  return std::make_unique<CanVisionLink>(url, std::move(codec), std::move(can_map), timeouts);
}

}  // namespace tdh::sim::plc
