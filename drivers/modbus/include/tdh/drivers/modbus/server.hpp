#pragma once
// Modbus servers (slaves) serving a plc_interface register image: TCP with
// several concurrent clients, and RTU on a serial line (the thesis' RS-232
// link) with the same map. Each runs on its own thread; the publisher only
// swaps snapshots in the image and is never blocked by a client, and a
// client is never blocked by the publisher (reads are copied from
// RegisterImage::read_words, lock-free and allocation-free).
//
//   TcpServer tcp(image, load_tcp_server_config(vision.child("modbus_tcp")));
//   tcp.start();   // throws std::runtime_error if the port cannot be bound
//
// The TCP server publishes its refusal counters in the input block itself
// (modbus_writes_refused, modbus_connections_refused,
// when the map has them), at most every 50 ms while refusals go on, so the
// PLC sees a hostile or misconfigured host without the publisher's help.
#include "tdh/drivers/modbus/access.hpp"
#include "tdh/drivers/modbus/context.hpp"
#include "tdh/drivers/modbus/repeat_limit.hpp"
#include "tdh/plc/register_image.hpp"

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

namespace tdh::config {
class YamlReader;
}

namespace tdh::drivers::modbus {

struct TcpServerConfig {
  bool enabled = true;
  std::string bind = "0.0.0.0";
  std::uint16_t port = 1502;   // 502 when run as the systemd service with CAP_NET_BIND_SERVICE
  int max_clients = 8;         // further connections are accepted and closed at once
  int max_clients_per_address = 4;  // so that one host (a reconnecting HMI) cannot take every slot
  AccessPolicy access;         // write_clients / read_clients; absent lists let every client in
  double idle_timeout_s = 60;  // a client silent this long is disconnected
  double frame_timeout_s = 1;  // a started frame must complete within this
};

struct RtuServerConfig {
  bool enabled = false;
  std::string device = "/dev/ttyS0";
  int baud = 19200;
  char parity = 'E';
  int data_bits = 8;
  int stop_bits = 1;
  int unit_id = 1;
  // A bad frame (line noise, CRC) is logged at most this often, with the
  // count of those not logged (the service sets it from logging.repeat_interval_s).
  double repeat_interval_s = 10.0;
};

// Sections `modbus_tcp` and `modbus_rtu` of config/vision.yaml.
TcpServerConfig load_tcp_server_config(const config::YamlReader& section);
RtuServerConfig load_rtu_server_config(const config::YamlReader& section);

struct ServerStats {
  std::uint64_t requests = 0;
  std::uint64_t exceptions = 0;
  std::uint64_t writes = 0;
  std::uint64_t connections = 0;     // accepted and served
  std::uint64_t refused = 0;         // connections refused: over max_clients or max_clients_per_address, or no rights
  std::uint64_t writes_refused = 0;  // FC06/FC16 from a client not in write_clients (exception 01, nothing written)
  std::uint64_t dropped = 0;         // garbage, truncated or wrong-length frames
  std::uint64_t idle_closed = 0;
  std::uint64_t active = 0;          // connections now
};

class TcpServer {
 public:
  TcpServer(plc::RegisterImage& image, TcpServerConfig cfg);
  ~TcpServer();
  TcpServer(const TcpServer&) = delete;
  TcpServer& operator=(const TcpServer&) = delete;

  void start();  // binds, listens and starts the thread
  void stop();   // joins; idempotent
  std::uint16_t port() const { return bound_port_; }  // the bound port (config port 0: ephemeral)
  ServerStats stats() const;

 private:
  struct Impl;
  void run();
  plc::RegisterImage& image_;
  TcpServerConfig cfg_;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::uint16_t bound_port_ = 0;
};

class RtuServer {
 public:
  RtuServer(plc::RegisterImage& image, RtuServerConfig cfg);
  ~RtuServer();
  RtuServer(const RtuServer&) = delete;
  RtuServer& operator=(const RtuServer&) = delete;

  void start();  // opens the serial device; throws std::runtime_error naming it
  void stop();
  ServerStats stats() const;

 private:
  void run();
  plc::RegisterImage& image_;
  RtuServerConfig cfg_;
  ContextPtr ctx_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> requests_{0}, exceptions_{0}, writes_{0}, dropped_{0};
  RepeatLimit warn_limit_;  // the server thread's
};

}  // namespace tdh::drivers::modbus
