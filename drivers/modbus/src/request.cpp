#include "tdh/drivers/modbus/request.hpp"

#include <array>
#include <span>

namespace tdh::drivers::modbus {

namespace {

constexpr std::uint8_t kFcReadHolding = 0x03;
constexpr std::uint8_t kFcReadInput = 0x04;
constexpr std::uint8_t kFcWriteSingle = 0x06;
constexpr std::uint8_t kFcWriteMultiple = 0x10;

RequestResult exception(modbus_t* ctx, const std::uint8_t* req, std::uint8_t fc, std::uint8_t code) {
  RequestResult r;
  r.function = fc;
  r.exception = code;
  r.outcome = modbus_reply_exception(ctx, req, code) < 0 ? RequestResult::Outcome::send_failed
                                                         : RequestResult::Outcome::exception;
  return r;
}

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

constexpr std::size_t kMbapLength = 7;  // transaction, protocol, length, unit

}  // namespace

bool is_write_function(std::uint8_t fc) { return fc == kFcWriteSingle || fc == kFcWriteMultiple; }
bool is_read_function(std::uint8_t fc) { return fc == kFcReadHolding || fc == kFcReadInput; }

int tcp_frame_length(const std::uint8_t* buf, std::size_t len) {
  if (len < kMbapLength) return 0;
  const std::uint16_t protocol = be16(buf + 2);
  const std::uint16_t mbap_len = be16(buf + 4);
  if (protocol != 0 || mbap_len < 2 || mbap_len > MODBUS_TCP_MAX_ADU_LENGTH - 6) return -1;
  const std::size_t frame = 6u + mbap_len;
  return len < frame ? 0 : static_cast<int>(frame);
}

RequestResult handle_request(modbus_t* ctx, const std::uint8_t* req, int length, plc::RegisterImage& image,
                             std::int64_t rx_time_ns, ClientRights rights) {
  const int hl = modbus_get_header_length(ctx);
  const int crc = hl == 1 ? 2 : 0;  // RTU frames end with a CRC, TCP frames do not
  const int pdu_len = length - hl - crc;
  RequestResult bad;
  bad.outcome = RequestResult::Outcome::malformed;
  if (pdu_len < 1) return bad;
  const std::uint8_t* pdu = req + hl;
  const std::uint8_t fc = pdu[0];
  bad.function = fc;
  if ((is_write_function(fc) && !rights.write) || (is_read_function(fc) && !rights.read)) {
    // Refused before the PDU is read: nothing of it reaches the image.
    RequestResult r = exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    if (r.outcome == RequestResult::Outcome::exception) r.outcome = RequestResult::Outcome::refused;
    return r;
  }

  switch (fc) {
    case kFcReadHolding:
    case kFcReadInput: {
      if (pdu_len != 5) return bad;
      const std::uint16_t address = be16(pdu + 1);
      const std::uint16_t count = be16(pdu + 3);
      if (count < 1 || count > MODBUS_MAX_READ_REGISTERS) return exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
      const plc::Block block = fc == kFcReadInput ? plc::Block::input : plc::Block::holding;
      // The requested words of one swap, copied without a lock or an
      // allocation (RegisterImage::read_words): no torn 32-bit values, no
      // half results, and a preempted publisher cannot delay the reply.
      std::array<std::uint16_t, MODBUS_MAX_READ_REGISTERS> words;
      if (!image.read_words(block, address, std::span<std::uint16_t>(words.data(), count))) {
        return exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
      }
      // A mapping that covers exactly the requested range; modbus_reply
      // only reads it for FC03/FC04.
      modbus_mapping_t mapping{};
      if (block == plc::Block::input) {
        mapping.start_input_registers = address;
        mapping.nb_input_registers = count;
        mapping.tab_input_registers = words.data();
      } else {
        mapping.start_registers = address;
        mapping.nb_registers = count;
        mapping.tab_registers = words.data();
      }
      RequestResult r;
      r.function = fc;
      if (modbus_reply(ctx, req, length, &mapping) < 0) r.outcome = RequestResult::Outcome::send_failed;
      return r;
    }
    case kFcWriteSingle:
    case kFcWriteMultiple: {
      std::uint16_t address = be16(pdu + (pdu_len >= 3 ? 1 : 0));
      std::array<std::uint16_t, MODBUS_MAX_WRITE_REGISTERS> values{};
      std::size_t count = 0;
      if (fc == kFcWriteSingle) {
        if (pdu_len != 5) return bad;
        values[0] = be16(pdu + 3);
        count = 1;
      } else {
        if (pdu_len < 6) return bad;
        count = be16(pdu + 3);
        const std::uint8_t bytes = pdu[5];
        if (pdu_len != 6 + bytes) return bad;
        if (count < 1 || count > MODBUS_MAX_WRITE_REGISTERS || bytes != 2 * count) {
          return exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
        }
        for (std::size_t i = 0; i < count; ++i) values[i] = be16(pdu + 6 + 2 * i);
      }
      plc::WriteResult w = image.write_holding(address, std::span<const std::uint16_t>(values.data(), count), rx_time_ns);
      if (w.status == plc::WriteStatus::illegal_address) {
        return exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
      }
      if (w.status == plc::WriteStatus::illegal_value) {
        return exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
      }
      // The image has the values; libmodbus builds the echo reply from a
      // scratch table that covers exactly the written range.
      std::array<std::uint16_t, MODBUS_MAX_WRITE_REGISTERS> scratch{};
      modbus_mapping_t mapping{};
      mapping.start_registers = address;
      mapping.nb_registers = static_cast<int>(count);
      mapping.tab_registers = scratch.data();
      RequestResult r;
      r.function = fc;
      r.wrote = true;
      if (modbus_reply(ctx, req, length, &mapping) < 0) r.outcome = RequestResult::Outcome::send_failed;
      return r;
    }
    default:
      return exception(ctx, req, fc, MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
  }
}

}  // namespace tdh::drivers::modbus
