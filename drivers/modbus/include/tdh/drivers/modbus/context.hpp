#pragma once
// One RAII owner for libmodbus' modbus_t, so every other file of the project
// holds a ContextPtr and never calls modbus_free / modbus_close by hand.
#include <modbus/modbus.h>

#include <memory>
#include <string>

namespace tdh::drivers::modbus {

struct ContextDeleter {
  void operator()(modbus_t* ctx) const noexcept;  // modbus_close + modbus_free
};
using ContextPtr = std::unique_ptr<modbus_t, ContextDeleter>;

// Throws std::runtime_error (bad arguments are a configuration problem).
ContextPtr make_tcp_context(const std::string& host, std::uint16_t port);
ContextPtr make_rtu_context(const std::string& device, int baud, char parity, int data_bits, int stop_bits);

// libmodbus' message for errno (modbus_strerror), as a std::string.
std::string modbus_error_text(int errnum);
// errno of a Modbus exception reply -> its exception code (1..11), else 0.
int exception_code_of(int errnum);

}  // namespace tdh::drivers::modbus
