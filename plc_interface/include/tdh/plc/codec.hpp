#pragma once
// Scaled-integer codecs between SI values and register words, one entry at a
// time. Pure functions, no allocation: safe on the publisher's hot path.
//
// Encoding (SI -> code), the rules docs/register_map.md states for the PLC:
//  1. NaN or infinity: never encoded; the entry's invalid code is written.
//  2. value outside [min, max]: the invalid code, or for entries marked
//     `out_of_range: saturate` (ages, latencies) the nearest range limit.
//  3. code = round(value / scale), halves away from zero, then clamped to the
//     codes of [min, max] (so rounding at a limit never leaves the range).
//  4. 32-bit codes: high word at the lower address.
// Decoding (code -> SI) flags the invalid code, codes outside the range and
// enum values that are not defined; a flagged value must not be obeyed.
#include "tdh/plc/register_map.hpp"

#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace tdh::plc {

enum class CodecStatus : std::uint8_t {
  ok,
  saturated,     // encoded, at a range limit (entry allows saturation)
  not_finite,    // NaN or infinity: invalid code written
  out_of_range,  // outside [min, max]: invalid code written / decoded value refused
  invalid_code,  // decoded the entry's invalid code
  not_in_enum,   // enum value not defined, or bit field with undefined bits set
  wrong_size,    // span shorter than the entry
};
std::string_view to_string(CodecStatus s);

struct Encoded {
  std::array<std::uint16_t, 2> words{};  // words[0] is at the entry's address
  CodecStatus status = CodecStatus::ok;
  bool valid() const { return status == CodecStatus::ok || status == CodecStatus::saturated; }
};

struct Decoded {
  double value = 0.0;  // SI; quiet NaN when !valid()
  std::uint32_t code = 0;  // raw pattern (16-bit types in the low half); i16/i32 as two's complement
  CodecStatus status = CodecStatus::ok;
  bool valid() const { return status == CodecStatus::ok; }
};

Encoded encode(const Entry& e, double value_si);
// The entry's invalid code as words (bit fields and counters: zero).
Encoded encode_invalid(const Entry& e);
// Decodes e.word_count() words.
Decoded decode(const Entry& e, std::span<const std::uint16_t> words);

// Signed integer code range of an entry (round(min/scale), round(max/scale)).
struct CodeRange {
  std::int64_t min = 0;
  std::int64_t max = 0;
};
CodeRange code_range(const Entry& e);

// Whole-block helpers for fieldbus clients (the soft PLC, tdh-regs), which
// read or write a block in one request.
// Decodes every entry of block b from words[0..] = addresses 0..; the result
// is indexed by EntryId (entries of the other block: status wrong_size).
std::vector<Decoded> decode_block(const RegisterMap& map, Block b, std::span<const std::uint16_t> words);
// Encodes a value by name into a block buffer (words[0] = address 0). Unknown
// name or a buffer too short: out_of_range / wrong_size, nothing written.
// An invalid value writes the invalid code and returns its status.
CodecStatus encode_into(const RegisterMap& map, std::string_view name, double value_si, std::span<std::uint16_t> words);

// Word helpers (high word first).
inline std::uint32_t join_words(std::uint16_t hi, std::uint16_t lo) { return (std::uint32_t{hi} << 16) | lo; }
inline std::array<std::uint16_t, 2> split_words(std::uint32_t v) {
  return {static_cast<std::uint16_t>(v >> 16), static_cast<std::uint16_t>(v & 0xFFFFu)};
}

}  // namespace tdh::plc
