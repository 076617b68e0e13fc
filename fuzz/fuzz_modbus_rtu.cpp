// RTU frames off a serial line, as the RTU server reads them: libmodbus'
// modbus_receive (unit id, CRC, length by function) on the bytes, then
// handle_request on each frame it returns, replies written back; after a
// bad frame the server flushes the line, as RtuServer::run does. The line
// is a socket pair whose far end has sent the input and closed.
#include "fuzz_common.hpp"
#include "tdh/drivers/modbus/context.hpp"
#include "tdh/drivers/modbus/request.hpp"

#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>

using namespace tdh;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static drivers::modbus::ContextPtr ctx = [] {
    auto c = drivers::modbus::make_rtu_context("/dev/null", 19200, 'E', 8, 1);
    modbus_set_slave(c.get(), 1);
    modbus_set_indication_timeout(c.get(), 0, 1000);
    modbus_set_byte_timeout(c.get(), 0, 1000);
    return c;
  }();
  if (size > 4096) return 0;  // more than a socket pair buffers without a reader
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) fuzz::violated("socketpair");
  if (size > 0 && ::send(sv[1], data, size, 0) != static_cast<ssize_t>(size)) fuzz::violated("send");
  ::shutdown(sv[1], SHUT_WR);
  plc::RegisterImage image(fuzz::product_map());
  modbus_set_socket(ctx.get(), sv[0]);
  std::uint8_t req[MODBUS_RTU_MAX_ADU_LENGTH];
  for (int k = 0; k < 256; ++k) {
    const int rc = modbus_receive(ctx.get(), req);
    if (rc == 0) continue;  // another unit's frame
    if (rc < 0) {
      if (errno == ECONNRESET || errno == ETIMEDOUT) break;  // the input is used up
      modbus_flush(ctx.get());
      continue;
    }
    const auto r = drivers::modbus::handle_request(ctx.get(), req, rc, image, 0);
    if (r.outcome == drivers::modbus::RequestResult::Outcome::malformed) modbus_flush(ctx.get());
  }
  modbus_set_socket(ctx.get(), -1);
  ::close(sv[0]);
  ::close(sv[1]);
  return 0;
}
