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
  };
  Outcome outcome = Outcome::replied;
  std::uint8_t function = 0;
  std::uint8_t exception = 0;
  bool wrote = false;  // an accepted write changed the holding block
};

// `req` starts with the transport header (MBAP for TCP, unit id for RTU) as
// libmodbus' modbus_receive returns it; `length` includes it (RTU: with CRC).
RequestResult handle_request(modbus_t* ctx, const std::uint8_t* req, int length, plc::RegisterImage& image,
                             std::int64_t rx_time_ns);

}  // namespace tdh::drivers::modbus
