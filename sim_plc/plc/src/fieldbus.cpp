#include "tdh/sim/plc/fieldbus.hpp"

#include "tdh/drivers/modbus/client.hpp"

#include <spdlog/spdlog.h>

#include <charconv>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace tdh::sim::plc {

namespace {
bool to_int(std::string_view s, int* out) {
  const auto* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, *out);
  return ec == std::errc() && p == end;
}

// "a=1&b=2" -> calls f(key, value); false if f refuses one.
template <typename F>
bool for_each_param(std::string_view q, F f) {
  while (!q.empty()) {
    const auto amp = q.find('&');
    std::string_view kv = q.substr(0, amp);
    q = amp == std::string_view::npos ? std::string_view{} : q.substr(amp + 1);
    const auto eq = kv.find('=');
    if (eq == std::string_view::npos) return false;
    if (!f(kv.substr(0, eq), kv.substr(eq + 1))) return false;
  }
  return true;
}
}  // namespace

std::optional<VisionUrl> parse_vision_url(const std::string& url, std::string* error) {
  VisionUrl u;
  u.text = url;
  std::string_view s = url;
  auto bad = [&](const std::string& why) -> std::optional<VisionUrl> {
    *error = "bad --vision URL '" + url + "': " + why +
             " (expected tcp://HOST:PORT, rtu:/dev/ttyX?baud=115200[&parity=N|E|O&data=8&stop=1] or can:IFACE)";
    return std::nullopt;
  };
  std::string_view query;
  if (const auto q = s.find('?'); q != std::string_view::npos) {
    query = s.substr(q + 1);
    s = s.substr(0, q);
  }
  if (s.starts_with("tcp://")) {
    u.kind = VisionUrl::Kind::tcp;
    s.remove_prefix(6);
    const auto colon = s.rfind(':');
    if (colon == std::string_view::npos) return bad("missing :PORT");
    u.host = std::string(s.substr(0, colon));
    int port = 0;
    if (u.host.empty()) return bad("missing host");
    if (!to_int(s.substr(colon + 1), &port) || port < 1 || port > 65535) return bad("port must be 1..65535");
    u.port = static_cast<std::uint16_t>(port);
  } else if (s.starts_with("rtu:")) {
    u.kind = VisionUrl::Kind::rtu;
    s.remove_prefix(4);
    if (s.starts_with("//")) s.remove_prefix(2);
    if (s.empty()) return bad("missing serial device");
    u.device = std::string(s);
  } else if (s.starts_with("can:")) {
    u.kind = VisionUrl::Kind::can;
    s.remove_prefix(4);
    if (s.starts_with("//")) s.remove_prefix(2);
    if (s.empty()) return bad("missing CAN interface");
    u.device = std::string(s);
  } else {
    return bad("unknown scheme");
  }
  std::string why;
  const bool ok = for_each_param(query, [&](std::string_view k, std::string_view v) {
    int n = 0;
    if (k == "unit") {
      if (!to_int(v, &n) || n < 0 || n > 247) return why = "unit must be 0..247", false;
      u.unit_id = n;
    } else if (k == "baud" && u.kind == VisionUrl::Kind::rtu) {
      if (!to_int(v, &n) || n < 300 || n > 4000000) return why = "baud must be 300..4000000", false;
      u.baud = n;
    } else if (k == "parity" && u.kind == VisionUrl::Kind::rtu) {
      if (v != "N" && v != "E" && v != "O") return why = "parity must be N, E or O", false;
      u.parity = v[0];
    } else if (k == "data" && u.kind == VisionUrl::Kind::rtu) {
      if (!to_int(v, &n) || n < 7 || n > 8) return why = "data bits must be 7 or 8", false;
      u.data_bits = n;
    } else if (k == "stop" && u.kind == VisionUrl::Kind::rtu) {
      if (!to_int(v, &n) || n < 1 || n > 2) return why = "stop bits must be 1 or 2", false;
      u.stop_bits = n;
    } else {
      return why = "unknown parameter '" + std::string(k) + "'", false;
    }
    return true;
  });
  if (!ok) return bad(why.empty() ? "malformed parameters" : why);
  return u;
}

namespace {
namespace mb = tdh::drivers::modbus;

class ModbusVisionLink final : public VisionLink {
 public:
  ModbusVisionLink(const VisionUrl& url, std::shared_ptr<const ContractCodec> codec, LinkTimeouts t)
      : url_(url), codec_(std::move(codec)), t_(t), client_(make_client(url)), block_(codec_->input_size()) {}

  bool open(std::string* error) override {
    if (!connect(t_.connect_s)) {
      *error = "cannot reach the vision box at " + url_.text + ": " + stats_.last_error;
      return false;
    }
    return true;
  }

  VisionInput exchange(double t_s, const PlcOutputs& out) override {
    if (!connected_) {
      if (t_s < next_reconnect_s_) return {};
      next_reconnect_s_ = t_s + t_.reconnect_interval_s;
      // A short connect timeout: reconnect attempts run inside the scan.
      if (!connect(std::min(t_.connect_s, t_.response_s * 2.0))) return {};
      ++stats_.reconnects;
      spdlog::info("vision link {}: reconnected", url_.text);
    }
    const mb::Status rs = client_.read_input(0, block_);
    if (!rs.ok()) {
      ++stats_.reads_failed;
      lost(rs, t_s);
      return {};
    }
    ++stats_.reads_ok;
    VisionInput in = codec_->decode_input(block_);
    const std::vector<std::uint16_t> words = codec_->encode_holding(out);
    const mb::Status ws = client_.write_registers(0, words);
    if (!ws.ok()) {
      ++stats_.writes_failed;
      stats_.last_error = ws.message;
      if (ws.kind == mb::Status::Kind::comm_error) lost(ws, t_s);
      return in;
    }
    // reference_pose lies apart from the block: written on change (and
    // again until the write succeeds).
    if (out.reference_pose != reference_pose_written_) {
      if (auto rp = codec_->encode_reference_pose(out)) {
        const mb::Status rs2 = client_.write_registers(rp->first, rp->second);
        if (rs2.ok()) {
          reference_pose_written_ = out.reference_pose;
        } else {
          ++stats_.writes_failed;
          stats_.last_error = rs2.message;
          if (rs2.kind == mb::Status::Kind::comm_error) lost(rs2, t_s);
        }
      }
    }
    if (connected_) write_pipe_diameter(out.pipe_diameter_m, t_s);
    return in;
  }

  const ExchangeStats& stats() const override { return stats_; }
  std::string describe() const override { return url_.text; }

 private:
  int reference_pose_written_ = -1;  // -1: never written (the box's initial value is unknown)
  static mb::Client make_client(const VisionUrl& u) {
    if (u.kind == VisionUrl::Kind::tcp) return mb::Client::tcp(u.host, u.port, u.unit_id);
    mb::RtuParams p;
    p.device = u.device;
    p.baud = u.baud;
    p.parity = u.parity;
    p.data_bits = u.data_bits;
    p.stop_bits = u.stop_bits;
    return mb::Client::rtu(p, u.unit_id);
  }

  // The job's pipe size, written once per change (and again after a
  // reconnect: a restarted box starts from its vision.yaml).
  void write_pipe_diameter(double m, double t_s) {
    if (!std::isfinite(m) || m == diameter_written_) return;
    const auto w = codec_->encode_pipe_diameter(m);
    if (!w) {
      spdlog::error("vision link {}: the register map has no writable pipe_diameter; {:.4f} m not sent", url_.text, m);
      diameter_written_ = m;
      return;
    }
    const mb::Status st = client_.write_registers(w->first, w->second);
    if (st.ok()) {
      spdlog::info("vision link {}: pipe_diameter {:.4f} m written (holding {})", url_.text, m, w->first);
    } else if (st.kind == mb::Status::Kind::exception) {
      ++stats_.writes_failed;
      stats_.last_error = st.message;
      spdlog::error("vision link {}: pipe_diameter {:.4f} m refused by the box: exception {:02d} ({})", url_.text, m,
                    st.exception, st.message);
    } else {
      ++stats_.writes_failed;
      lost(st, t_s);
      return;  // sent again once reconnected
    }
    diameter_written_ = m;
  }

  bool connect(double timeout_s) {
    // libmodbus bounds its TCP connect by the response timeout.
    client_.set_response_timeout(timeout_s);
    const mb::Status st = client_.connect();
    if (!st.ok()) {
      stats_.last_error = st.message;
      client_.close();
      return false;
    }
    client_.set_response_timeout(t_.response_s);
    connected_ = true;
    diameter_written_ = NAN;
    return true;
  }

  void lost(const mb::Status& st, double t_s) {
    stats_.last_error = st.message;
    if (st.kind == mb::Status::Kind::comm_error) {
      if (connected_) spdlog::warn("vision link {}: lost ({})", url_.text, st.message);
      client_.close();
      connected_ = false;
      reference_pose_written_ = -1;
      next_reconnect_s_ = t_s + t_.reconnect_interval_s;
    }
  }

  VisionUrl url_;
  std::shared_ptr<const ContractCodec> codec_;
  LinkTimeouts t_;
  mb::Client client_;
  std::vector<std::uint16_t> block_;
  bool connected_ = false;
  double diameter_written_ = NAN;  // the pipe_diameter last written (NaN: none since connecting)
  double next_reconnect_s_ = 0.0;
  ExchangeStats stats_;
};
}  // namespace

std::unique_ptr<VisionLink> make_vision_link(const VisionUrl& url, std::shared_ptr<const ContractCodec> codec,
                                             LinkTimeouts timeouts, std::shared_ptr<const tdh::plc::CanMap> can_map) {
  if (url.kind == VisionUrl::Kind::can) {
    if (!can_map) throw std::invalid_argument("CAN link " + url.text + ": the register map has no can: section");
    return make_can_vision_link(url, std::move(codec), std::move(can_map), timeouts);
  }
  return std::make_unique<ModbusVisionLink>(url, std::move(codec), timeouts);
}

}  // namespace tdh::sim::plc
