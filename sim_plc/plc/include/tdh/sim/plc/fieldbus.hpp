#pragma once
// The fieldbus master of the soft PLC. Every scan it reads the whole vision
// input block in ONE request (one consistent snapshot, DESIGN.md section 6)
// and writes the holding block (heartbeat, encoder feedback, command) in one
// FC16. The transport is chosen by a URL:
//   tcp://127.0.0.1:1502[?unit=1]
//   rtu:/dev/ttyUSB0?baud=115200[&parity=E&data=8&stop=1&unit=1]
//   can:vcan0   SocketCAN by the `can:` section of the register map: each scan
//               takes the latest frames the box sent (can_contract_io.hpp) and
//               sends the PLC frames that are due
// The link never blocks longer than its configured timeouts: a dead box is
// reported as link_ok = false, and reconnection is retried in the background
// of the scan at most every reconnect_interval_s.
#include "tdh/sim/plc/contract_io.hpp"
#include "tdh/sim/plc/vision_io.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace tdh::plc {
class CanMap;
}

namespace tdh::sim::plc {

struct VisionUrl {
  enum class Kind : std::uint8_t { tcp, rtu, can };
  Kind kind = Kind::tcp;
  std::string host = "127.0.0.1";
  std::uint16_t port = 1502;
  std::string device;  // rtu: serial device; can: interface
  int baud = 115200;
  char parity = 'N';
  int data_bits = 8;
  int stop_bits = 1;
  int unit_id = 1;
  std::string text;    // as given
};
// nullopt with *error set on a malformed URL.
std::optional<VisionUrl> parse_vision_url(const std::string& url, std::string* error);

struct LinkTimeouts {
  double connect_s = 1.0;
  double response_s = 0.05;
  double reconnect_interval_s = 0.5;
};

struct ExchangeStats {
  std::uint64_t reads_ok = 0;
  std::uint64_t reads_failed = 0;
  std::uint64_t writes_failed = 0;
  std::uint64_t reconnects = 0;
  std::string last_error;
};

// The seam for transports: Modbus TCP/RTU and CAN.
class VisionLink {
 public:
  virtual ~VisionLink() = default;
  // First connection; false with *error when the box cannot be reached
  // within the connect timeout.
  virtual bool open(std::string* error) = 0;
  // One scan's exchange at t_s: read the input block, write the outputs.
  // Never throws; a failure gives VisionInput{link_ok = false}.
  virtual VisionInput exchange(double t_s, const PlcOutputs& out) = 0;
  virtual const ExchangeStats& stats() const = 0;
  virtual std::string describe() const = 0;
};

// CAN needs the map's `can:` section (can_map); throws std::invalid_argument
// without it, and config::ConfigError when it lacks a frame the PLC needs.
// On CAN, open() waits up to connect_s for the box's heartbeat frame.
std::unique_ptr<VisionLink> make_vision_link(const VisionUrl& url, std::shared_ptr<const ContractCodec> codec,
                                             LinkTimeouts timeouts,
                                             std::shared_ptr<const tdh::plc::CanMap> can_map = nullptr);
std::unique_ptr<VisionLink> make_can_vision_link(const VisionUrl& url, std::shared_ptr<const ContractCodec> codec,
                                                 std::shared_ptr<const tdh::plc::CanMap> can_map, LinkTimeouts timeouts);

}  // namespace tdh::sim::plc
