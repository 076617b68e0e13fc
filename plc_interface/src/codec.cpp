#include "tdh/plc/codec.hpp"

#include <bit>
#include <cmath>
#include <limits>

namespace tdh::plc {

std::string_view to_string(CodecStatus s) {
  switch (s) {
    case CodecStatus::ok: return "ok";
    case CodecStatus::saturated: return "saturated";
    case CodecStatus::not_finite: return "not finite";
    case CodecStatus::out_of_range: return "out of range";
    case CodecStatus::invalid_code: return "invalid code";
    case CodecStatus::not_in_enum: return "not defined";
    case CodecStatus::wrong_size: return "wrong size";
  }
  return "?";
}

CodeRange code_range(const Entry& e) {
  // std::round: halves away from zero, the documented rounding.
  return {static_cast<std::int64_t>(std::round(e.min / e.scale)), static_cast<std::int64_t>(std::round(e.max / e.scale))};
}

namespace {

Encoded from_pattern(const Entry& e, std::uint32_t pattern, CodecStatus st) {
  Encoded out;
  out.status = st;
  if (e.is_32bit()) {
    out.words = split_words(pattern);
  } else {
    out.words = {static_cast<std::uint16_t>(pattern & 0xFFFFu), 0};
  }
  return out;
}

bool bits_defined(const Entry& e, std::uint32_t code) {
  std::uint32_t mask = 0;
  for (const auto& b : e.bits) mask |= 1u << b.bit;
  return (code & ~mask) == 0;
}

}  // namespace

Encoded encode_invalid(const Entry& e) {
  auto code = e.invalid_code();
  return from_pattern(e, code.value_or(0), code ? CodecStatus::out_of_range : CodecStatus::ok);
}

Encoded encode(const Entry& e, double v) {
  if (!std::isfinite(v)) {
    Encoded out = encode_invalid(e);
    out.status = CodecStatus::not_finite;
    return out;
  }
  CodecStatus st = CodecStatus::ok;
  if (v < e.min || v > e.max) {
    if (e.out_of_range != OutOfRange::saturate) {
      Encoded out = encode_invalid(e);
      out.status = CodecStatus::out_of_range;
      return out;
    }
    v = v < e.min ? e.min : e.max;
    st = CodecStatus::saturated;
  }
  if (e.type == ValueType::f32) {
    auto f = static_cast<float>(v / e.scale);
    return from_pattern(e, std::bit_cast<std::uint32_t>(f), st);
  }
  const CodeRange cr = code_range(e);
  auto code = static_cast<std::int64_t>(std::round(v / e.scale));
  // Rounding at a range limit saturates to the limit's code.
  if (code < cr.min) code = cr.min;
  if (code > cr.max) code = cr.max;
  if (e.type == ValueType::enumeration && !e.enum_by_value(static_cast<std::uint16_t>(code))) {
    Encoded out = encode_invalid(e);
    out.status = CodecStatus::not_in_enum;
    return out;
  }
  if (e.type == ValueType::bits && !bits_defined(e, static_cast<std::uint32_t>(code))) {
    return from_pattern(e, static_cast<std::uint32_t>(code), CodecStatus::not_in_enum);
  }
  return from_pattern(e, static_cast<std::uint32_t>(code), st);
}

Decoded decode(const Entry& e, std::span<const std::uint16_t> words) {
  Decoded d;
  d.value = std::numeric_limits<double>::quiet_NaN();
  if (words.size() < e.word_count()) {
    d.status = CodecStatus::wrong_size;
    return d;
  }
  d.code = e.is_32bit() ? join_words(words[0], words[1]) : words[0];
  auto inv = e.invalid_code();
  if (inv && d.code == *inv) {
    d.status = CodecStatus::invalid_code;
    return d;
  }
  double value = 0.0;
  switch (e.type) {
    case ValueType::u16:
    case ValueType::u32:
    case ValueType::bits:
    case ValueType::enumeration: value = static_cast<double>(d.code) * e.scale; break;
    case ValueType::i16: value = static_cast<double>(static_cast<std::int16_t>(d.code)) * e.scale; break;
    case ValueType::i32: value = static_cast<double>(static_cast<std::int32_t>(d.code)) * e.scale; break;
    case ValueType::f32: {
      float f = std::bit_cast<float>(d.code);
      if (!std::isfinite(f)) {
        d.status = CodecStatus::not_finite;
        return d;
      }
      value = static_cast<double>(f) * e.scale;
      break;
    }
  }
  if (e.type == ValueType::enumeration && !e.enum_by_value(static_cast<std::uint16_t>(d.code))) {
    d.status = CodecStatus::not_in_enum;
    return d;
  }
  if (e.type == ValueType::bits) {
    d.value = value;
    d.status = bits_defined(e, d.code) ? CodecStatus::ok : CodecStatus::not_in_enum;
    return d;
  }
  if (e.type == ValueType::f32) {
    // Compare in float so that a limit such as 1.1 (not exact in float) is still inside.
    const float f = std::bit_cast<float>(d.code);
    if (f < static_cast<float>(e.min / e.scale) || f > static_cast<float>(e.max / e.scale)) {
      d.status = CodecStatus::out_of_range;
      return d;
    }
  } else {
    const CodeRange cr = code_range(e);
    std::int64_t sc = e.type == ValueType::i16   ? static_cast<std::int16_t>(d.code)
                      : e.type == ValueType::i32 ? static_cast<std::int32_t>(d.code)
                                                 : static_cast<std::int64_t>(d.code);
    if (sc < cr.min || sc > cr.max) {
      d.status = CodecStatus::out_of_range;
      return d;
    }
  }
  d.value = value;
  return d;
}

std::vector<Decoded> decode_block(const RegisterMap& map, Block b, std::span<const std::uint16_t> words) {
  std::vector<Decoded> out(map.entries().size());
  for (auto& d : out) {
    d.value = std::numeric_limits<double>::quiet_NaN();
    d.status = CodecStatus::wrong_size;
  }
  for (EntryId id : map.block_entries(b)) {
    const Entry& e = map.entry(id);
    if (std::size_t{e.address} + e.word_count() > words.size()) continue;
    out[id] = decode(e, words.subspan(e.address, e.word_count()));
  }
  return out;
}

CodecStatus encode_into(const RegisterMap& map, std::string_view name, double value_si, std::span<std::uint16_t> words) {
  const Entry* e = map.find(name);
  if (!e) return CodecStatus::out_of_range;
  if (std::size_t{e->address} + e->word_count() > words.size()) return CodecStatus::wrong_size;
  Encoded enc = encode(*e, value_si);
  for (unsigned i = 0; i < e->word_count(); ++i) words[e->address + i] = enc.words[i];
  return enc.status;
}

}  // namespace tdh::plc
