#include "tdh/drivers/modbus/context.hpp"

#include <cerrno>
#include <stdexcept>

namespace tdh::drivers::modbus {

void ContextDeleter::operator()(modbus_t* ctx) const noexcept {
  if (ctx == nullptr) return;
  modbus_close(ctx);
  modbus_free(ctx);
}

ContextPtr make_tcp_context(const std::string& host, std::uint16_t port) {
  // _pi accepts host names ("localhost") as well as addresses.
  const std::string service = std::to_string(port);
  ContextPtr ctx(modbus_new_tcp_pi(host.c_str(), service.c_str()));
  if (!ctx) throw std::runtime_error("modbus TCP " + host + ":" + service + ": " + modbus_error_text(errno));
  return ctx;
}

ContextPtr make_rtu_context(const std::string& device, int baud, char parity, int data_bits, int stop_bits) {
  ContextPtr ctx(modbus_new_rtu(device.c_str(), baud, parity, data_bits, stop_bits));
  if (!ctx) throw std::runtime_error("modbus RTU " + device + ": " + modbus_error_text(errno));
  return ctx;
}

std::string modbus_error_text(int errnum) { return modbus_strerror(errnum); }

int exception_code_of(int errnum) {
  if (errnum > MODBUS_ENOBASE && errnum < MODBUS_ENOBASE + MODBUS_EXCEPTION_MAX) return errnum - MODBUS_ENOBASE;
  return 0;
}

}  // namespace tdh::drivers::modbus
