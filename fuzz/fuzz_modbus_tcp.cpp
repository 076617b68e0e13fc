// The Modbus TCP request path as one connection sees it: a byte stream cut
// into frames by the MBAP header (tcp_frame_length), each answered from the
// register image by handle_request with the client's rights, the replies
// sent on a real socket. Input: byte 0 = rights (bit 0 read, bit 1 write),
// the rest = what the client sent.
// Properties: a client without the write right never changes the holding
// block; a frame length is never beyond the bytes received.
#include "fuzz_common.hpp"
#include "tdh/drivers/modbus/context.hpp"
#include "tdh/drivers/modbus/request.hpp"

#include <sys/socket.h>

#include <algorithm>
#include <vector>

using namespace tdh;

namespace {

struct Sockets {
  int box = -1, client = -1;
  Sockets() {
    int sv[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) fuzz::violated("socketpair");
    box = sv[0];
    client = sv[1];
  }
  void drain() const {
    std::uint8_t buf[4096];
    while (::recv(client, buf, sizeof buf, MSG_DONTWAIT) > 0) {
    }
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const Sockets sockets;
  static drivers::modbus::ContextPtr ctx = drivers::modbus::make_tcp_context("127.0.0.1", 1502);
  if (size < 1) return 0;
  drivers::modbus::ClientRights rights;
  rights.read = (data[0] & 1) != 0;
  rights.write = (data[0] & 2) != 0;
  plc::RegisterImage image(fuzz::product_map());
  const auto before = image.holding();
  modbus_set_socket(ctx.get(), sockets.box);

  std::vector<std::uint8_t> stream(data + 1, data + size);
  std::size_t pos = 0;
  while (pos < stream.size()) {
    const int len = drivers::modbus::tcp_frame_length(stream.data() + pos, stream.size() - pos);
    if (len <= 0) break;  // incomplete (wait for more) or not Modbus (drop the connection)
    if (static_cast<std::size_t>(len) > stream.size() - pos) fuzz::violated("frame longer than the bytes received");
    // The server hands libmodbus a buffer of MODBUS_TCP_MAX_ADU_LENGTH; so does this.
    std::vector<std::uint8_t> frame(stream.begin() + static_cast<std::ptrdiff_t>(pos),
                                    stream.begin() + static_cast<std::ptrdiff_t>(pos) + len);
    frame.resize(MODBUS_TCP_MAX_ADU_LENGTH);
    const auto r = drivers::modbus::handle_request(ctx.get(), frame.data(), len, image, 0, rights);
    sockets.drain();
    if (r.outcome == drivers::modbus::RequestResult::Outcome::malformed) break;
    pos += static_cast<std::size_t>(len);
  }
  if (!rights.write) {
    const auto after = image.holding();
    if (!std::equal(after->words().begin(), after->words().end(), before->words().begin())) {
      fuzz::violated("a client without the write right changed the holding block");
    }
  }
  modbus_set_socket(ctx.get(), -1);
  return 0;
}
