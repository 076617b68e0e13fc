#pragma once
// A small Modbus client (master) over TCP or RTU, for tdh-regs and the soft
// PLC. Errors are values: a Status says ok, a Modbus exception (with its
// code) or a communication failure (with libmodbus' message).
//
//   auto c = Client::tcp("127.0.0.1", 1502);
//   if (auto st = c.connect(); !st.ok()) ...
//   std::vector<uint16_t> block(map.input_size());
//   Status st = c.read_input(0, block);
#include "tdh/drivers/modbus/context.hpp"

#include <cstdint>
#include <span>
#include <string>

namespace tdh::drivers::modbus {

struct Status {
  enum class Kind { ok, exception, comm_error };
  Kind kind = Kind::ok;
  int exception = 0;  // Modbus exception code when kind == exception (2: illegal address, 3: illegal value)
  std::string message;
  bool ok() const { return kind == Kind::ok; }
};

struct RtuParams {
  std::string device;
  int baud = 19200;
  char parity = 'E';  // 'N', 'E' or 'O'
  int data_bits = 8;
  int stop_bits = 1;
};

class Client {
 public:
  static Client tcp(const std::string& host, std::uint16_t port, int unit_id = 1);
  static Client rtu(const RtuParams& params, int unit_id = 1);

  Status connect();
  void close();
  void set_response_timeout(double seconds);

  // Reads out.size() registers (1..125) starting at the 0-based address.
  Status read_input(std::uint16_t address, std::span<std::uint16_t> out);    // FC04
  Status read_holding(std::uint16_t address, std::span<std::uint16_t> out);  // FC03
  Status write_register(std::uint16_t address, std::uint16_t value);        // FC06
  Status write_registers(std::uint16_t address, std::span<const std::uint16_t> values);  // FC16

  modbus_t* raw() { return ctx_.get(); }

 private:
  explicit Client(ContextPtr ctx) : ctx_(std::move(ctx)) {}
  Status result(int rc) const;
  ContextPtr ctx_;
};

}  // namespace tdh::drivers::modbus
