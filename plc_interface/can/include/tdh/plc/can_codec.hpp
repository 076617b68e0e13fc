#pragma once
// CAN frame codecs: signals <-> payload bits, physical values <-> raw codes,
// and whole frames <-> the register image. Pure functions without
// allocation, so the publisher can call them every cycle (thesis-independent:
// this is the fieldbus boundary, the only place scaled integers exist).
#include "tdh/plc/can_map.hpp"
#include "tdh/plc/codec.hpp"
#include "tdh/plc/register_image.hpp"

#include <array>
#include <cstddef>
#include <cstdint>

namespace tdh::plc {

struct CanPayload {
  std::uint8_t dlc = 0;
  std::array<std::uint8_t, 8> data{};
};

// Bit access by the signal's start bit, length and byte order (DBC rules).
std::uint64_t extract_raw(const CanSignal& s, const std::array<std::uint8_t, 8>& data);
void insert_raw(const CanSignal& s, std::uint64_t raw, std::array<std::uint8_t, 8>& data);
// Two's-complement interpretation of a raw pattern for signed signals.
std::int64_t raw_as_integer(const CanSignal& s, std::uint64_t raw);

struct EncodedSignal {
  std::uint64_t raw = 0;  // length-bit pattern
  CodecStatus status = CodecStatus::ok;
  bool valid() const { return status == CodecStatus::ok || status == CodecStatus::saturated; }
};
// Physical value -> raw, by the same rules as the register codec: NaN or
// infinity and (unless the entry saturates) values outside the range give the
// invalid code; code kinds take the register code (value / entry scale);
// counters wrap to the signal's length.
EncodedSignal encode_signal(const CanSignal& s, double physical);

struct DecodedSignal {
  double value = 0.0;  // physical, NaN when !valid()
  std::uint64_t raw = 0;
  CodecStatus status = CodecStatus::ok;
  bool valid() const { return status == CodecStatus::ok; }
};
DecodedSignal decode_signal(const CanSignal& s, std::uint64_t raw);

// A tx frame built from the input block: each signal carries the value of
// its entry, or the invalid code while the entry is invalid.
CanPayload encode_frame(const CanFrameDef& f, const BlockSnapshot& input);

inline constexpr std::size_t kMaxCanSignals = 64;
struct DecodedFrame {
  std::array<DecodedSignal, kMaxCanSignals> signals{};  // same order as f.signals
  std::size_t count = 0;
  bool dlc_ok = true;  // false: payload shorter than the frame's DLC, nothing decoded
};
DecodedFrame decode_frame(const CanFrameDef& f, const CanPayload& p);

// An rx frame into the holding block, all signals in one atomic write through
// RegisterImage::write_holding_values (the same validation as a Modbus write:
// a value outside the range or an invalid code refuses the whole frame).
WriteResult write_frame(const CanFrameDef& f, const CanPayload& p, RegisterImage& image, std::int64_t rx_time_ns);

}  // namespace tdh::plc
