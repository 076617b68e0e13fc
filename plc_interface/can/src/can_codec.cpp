#include "tdh/plc/can_codec.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

namespace tdh::plc {

namespace {

static_assert(std::endian::native == std::endian::little, "payload word helpers assume a little-endian host");

std::uint64_t load_le(const std::array<std::uint8_t, 8>& d) {
  std::uint64_t w = 0;
  std::memcpy(&w, d.data(), 8);
  return w;
}

void store_le(std::uint64_t w, std::array<std::uint8_t, 8>& d) { std::memcpy(d.data(), &w, 8); }

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

std::uint64_t extract_raw(const CanSignal& s, const std::array<std::uint8_t, 8>& data) {
  std::uint64_t w = load_le(data);
  if (s.byte_order == ByteOrder::motorola) w = __builtin_bswap64(w);
  return (w >> s.shift) & s.value_mask;
}

void insert_raw(const CanSignal& s, std::uint64_t raw, std::array<std::uint8_t, 8>& data) {
  std::uint64_t w = load_le(data);
  if (s.byte_order == ByteOrder::motorola) w = __builtin_bswap64(w);
  w = (w & ~(s.value_mask << s.shift)) | ((raw & s.value_mask) << s.shift);
  if (s.byte_order == ByteOrder::motorola) w = __builtin_bswap64(w);
  store_le(w, data);
}

std::int64_t raw_as_integer(const CanSignal& s, std::uint64_t raw) {
  raw &= s.value_mask;
  if (s.is_signed && (raw >> (s.length - 1)) != 0) {
    return static_cast<std::int64_t>(raw | ~s.value_mask);
  }
  return static_cast<std::int64_t>(raw);
}

EncodedSignal encode_signal(const CanSignal& s, double physical) {
  const Entry& e = *s.register_entry;
  const std::uint64_t invalid = s.invalid_raw.value_or(0);
  if (!std::isfinite(physical)) return {invalid, CodecStatus::not_finite};
  switch (s.kind) {
    case SignalKind::counter: {
      const double code = std::round(physical / e.scale);
      if (code < 0) return {invalid, CodecStatus::out_of_range};
      return {static_cast<std::uint64_t>(code) & s.value_mask, CodecStatus::ok};
    }
    case SignalKind::code: {
      const double code = std::round(physical / e.scale);
      if (code < 0 || code > static_cast<double>(s.raw_max)) return {invalid, CodecStatus::out_of_range};
      const auto c = static_cast<std::uint64_t>(code);
      if (e.type == ValueType::enumeration && e.enum_by_value(static_cast<std::uint16_t>(c)) == nullptr) {
        return {invalid, CodecStatus::not_in_enum};
      }
      return {c, CodecStatus::ok};
    }
    case SignalKind::scaled: break;
  }
  CodecStatus status = CodecStatus::ok;
  if (physical < s.min || physical > s.max) {
    if (e.out_of_range != OutOfRange::saturate) return {invalid, CodecStatus::out_of_range};
    status = CodecStatus::saturated;
  }
  // Round half away from zero, then clamp so rounding at a limit stays in range.
  std::int64_t raw = std::llround((physical - s.offset) / s.scale);
  if (raw < s.raw_min) raw = s.raw_min;
  if (raw > s.raw_max) raw = s.raw_max;
  return {static_cast<std::uint64_t>(raw) & s.value_mask, status};
}

DecodedSignal decode_signal(const CanSignal& s, std::uint64_t raw) {
  const Entry& e = *s.register_entry;
  raw &= s.value_mask;
  DecodedSignal d;
  d.raw = raw;
  if (s.invalid_raw && raw == *s.invalid_raw) {
    d.value = kNaN;
    d.status = CodecStatus::invalid_code;
    return d;
  }
  switch (s.kind) {
    case SignalKind::counter: d.value = static_cast<double>(raw) * e.scale; return d;
    case SignalKind::code:
      if (e.type == ValueType::enumeration && e.enum_by_value(static_cast<std::uint16_t>(raw)) == nullptr) {
        d.value = kNaN;
        d.status = CodecStatus::not_in_enum;
        return d;
      }
      d.value = static_cast<double>(raw) * e.scale;
      return d;
    case SignalKind::scaled: break;
  }
  const std::int64_t code = raw_as_integer(s, raw);
  if (code < s.raw_min || code > s.raw_max) {
    d.value = kNaN;
    d.status = CodecStatus::out_of_range;
    return d;
  }
  d.value = static_cast<double>(code) * s.scale + s.offset;
  return d;
}

CanPayload encode_frame(const CanFrameDef& f, const BlockSnapshot& input) {
  CanPayload p;
  p.dlc = f.dlc;
  for (const CanSignal& s : f.signals) {
    const Decoded d = input.get(s.entry);
    std::uint64_t raw = 0;
    switch (s.kind) {
      case SignalKind::counter: raw = d.code & s.value_mask; break;
      case SignalKind::code: raw = d.valid() ? d.code : s.invalid_raw.value_or(d.code); break;
      case SignalKind::scaled: raw = d.valid() ? encode_signal(s, d.value).raw : s.invalid_raw.value_or(0); break;
    }
    insert_raw(s, raw, p.data);
  }
  return p;
}

DecodedFrame decode_frame(const CanFrameDef& f, const CanPayload& p) {
  DecodedFrame out;
  if (p.dlc < f.dlc) {
    out.dlc_ok = false;
    return out;
  }
  out.count = f.signals.size();
  for (std::size_t i = 0; i < f.signals.size(); ++i) {
    const CanSignal& s = f.signals[i];
    out.signals[i] = decode_signal(s, extract_raw(s, p.data));
  }
  return out;
}

WriteResult write_frame(const CanFrameDef& f, const CanPayload& p, RegisterImage& image, std::int64_t rx_time_ns) {
  const DecodedFrame d = decode_frame(f, p);
  if (!d.dlc_ok) return WriteResult{WriteStatus::illegal_value, nullptr, CodecStatus::wrong_size, 0};
  std::array<RegisterImage::NamedValue, kMaxCanSignals> values{};
  for (std::size_t i = 0; i < d.count; ++i) {
    const CanSignal& s = f.signals[i];
    if (!d.signals[i].valid()) {
      return WriteResult{WriteStatus::illegal_value, s.register_entry, d.signals[i].status, s.register_entry->address};
    }
    values[i] = RegisterImage::NamedValue{s.name, d.signals[i].value};
  }
  return image.write_holding_values(std::span<const RegisterImage::NamedValue>(values.data(), d.count), rx_time_ns);
}

}  // namespace tdh::plc
