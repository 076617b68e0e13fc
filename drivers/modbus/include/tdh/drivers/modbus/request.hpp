#pragma once
// Answers one Modbus request (an indication already framed by the caller)
// from the register image, through libmodbus' modbus_reply /
// modbus_reply_exception so the bytes on the wire are libmodbus' own.
//
// Reads (FC03, FC04) are answered from the words of ONE swap of the block,
// copied once per request by RegisterImage::read_words (no lock, no
// allocation, never waiting for the publisher): a PLC reading the whole
// input block never sees a torn 32-bit value or half of a result. Writes (FC06, FC16) go through
// RegisterImage::write_holding, all or nothing. Exceptions:
//   01 illegal function   any other function code
//   02 illegal address    outside the block, unmapped, read-only, half of a 32-bit entry
//   03 illegal value      quantity outside 1..125 (1..123 for FC16), value outside the range
// and 01 as well for a read or a write from a client without the right to it
// (modbus_tcp.read_clients / write_clients): see tcp_server.cpp for why 01.
#include "tdh/drivers/modbus/access.hpp"
#include "tdh/plc/register_image.hpp"

#include <modbus/modbus.h>

#include <cstdint>

namespace tdh::drivers::modbus {

struct RequestResult {
  enum class Outcome {
    replied,    // a normal reply was sent
    exception,  // an exception reply was sent
    malformed,  // the frame is inconsistent (length vs function): caller drops the connection
    send_failed,
    refused,    // a read or write the client has no right to: exception 01 sent, nothing changed
  };
  Outcome outcome = Outcome::replied;
  std::uint8_t function = 0;
  std::uint8_t exception = 0;
  bool wrote = false;  // an accepted write changed the holding block
};

// `req` starts with the transport header (MBAP for TCP, unit id for RTU) as
// libmodbus' modbus_receive returns it; `length` includes it (RTU: with CRC).
RequestResult handle_request(modbus_t* ctx, const std::uint8_t* req, int length, plc::RegisterImage& image,
                             std::int64_t rx_time_ns, ClientRights rights = {});

bool is_write_function(std::uint8_t fc);  // FC06, FC16
bool is_read_function(std::uint8_t fc);   // FC03, FC04

// Modbus TCP framing of the bytes received so far on one connection: the
// length of the first complete frame (MBAP header + PDU), 0 while it is
// still incomplete, -1 when the MBAP header is not Modbus (protocol id not 0,
// length outside 2..254): the connection is then dropped, as no frame
// boundary can be trusted after it.
int tcp_frame_length(const std::uint8_t* buf, std::size_t len);

}  // namespace tdh::drivers::modbus
