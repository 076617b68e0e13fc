#include "tdh/drivers/modbus/client.hpp"

#include <cerrno>
#include <cmath>

namespace tdh::drivers::modbus {

Client Client::tcp(const std::string& host, std::uint16_t port, int unit_id) {
  Client c(make_tcp_context(host, port));
  modbus_set_slave(c.ctx_.get(), unit_id);
  return c;
}

Client Client::rtu(const RtuParams& p, int unit_id) {
  Client c(make_rtu_context(p.device, p.baud, p.parity, p.data_bits, p.stop_bits));
  modbus_set_slave(c.ctx_.get(), unit_id);
  return c;
}

Status Client::connect() {
  if (modbus_connect(ctx_.get()) != 0) {
    return {Status::Kind::comm_error, 0, "connect: " + modbus_error_text(errno)};
  }
  // A serial line keeps what arrived while nobody listened (the reply to a
  // request that timed out before a reconnect): the next request would read
  // it as its answer and fail as invalid data, again and again.
  modbus_flush(ctx_.get());
  return {};
}

void Client::close() { modbus_close(ctx_.get()); }

void Client::set_response_timeout(double seconds) {
  const double whole = std::floor(seconds);
  modbus_set_response_timeout(ctx_.get(), static_cast<std::uint32_t>(whole),
                              static_cast<std::uint32_t>((seconds - whole) * 1e6));
}

Status Client::result(int rc) const {
  if (rc >= 0) return {};
  const int err = errno;
  if (int code = exception_code_of(err); code != 0) return {Status::Kind::exception, code, modbus_error_text(err)};
  // After a timeout or a garbled reply, drop whatever is still on the line so
  // that the next request is not answered by this one's late reply.
  modbus_flush(ctx_.get());
  return {Status::Kind::comm_error, 0, modbus_error_text(err)};
}

Status Client::read_input(std::uint16_t address, std::span<std::uint16_t> out) {
  return result(modbus_read_input_registers(ctx_.get(), address, static_cast<int>(out.size()), out.data()));
}

Status Client::read_holding(std::uint16_t address, std::span<std::uint16_t> out) {
  return result(modbus_read_registers(ctx_.get(), address, static_cast<int>(out.size()), out.data()));
}

Status Client::write_register(std::uint16_t address, std::uint16_t value) {
  return result(modbus_write_register(ctx_.get(), address, value));
}

Status Client::write_registers(std::uint16_t address, std::span<const std::uint16_t> values) {
  return result(modbus_write_registers(ctx_.get(), address, static_cast<int>(values.size()), values.data()));
}

}  // namespace tdh::drivers::modbus
