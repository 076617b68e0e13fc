#include "tdh/plc/value_text.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace tdh::plc {

int resolution_decimals(double scale) {
  const double s = std::abs(scale);
  if (!(s > 0.0) || !std::isfinite(s)) return 0;
  double p = 1.0;
  for (int d = 0; d <= 12; ++d, p *= 10.0) {
    const double m = s * p;
    // 0.0001 * 1e4 is 1 within a few ulps, not exactly; a decimal scale's
    // digits are a small integer, so an absolute tolerance tells them apart
    // from a fraction such as 1/3 at any d.
    if (std::round(m) >= 1.0 && std::abs(m - std::round(m)) <= 1e-6) return d;
  }
  return std::min(12, std::max(0, static_cast<int>(std::ceil(-std::log10(s))) + 1));
}

std::string format_fixed(double value, int decimals) {
  if (!std::isfinite(value)) return std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
  double r = round_to_decimals(value, decimals);
  if (r == 0.0) r = 0.0;  // no "-0.0000"
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, r);
  return buf;
}

double round_to_decimals(double value, int decimals) {
  if (!std::isfinite(value)) return value;
  const double p = std::pow(10.0, decimals);
  const double scaled = value * p;
  if (std::abs(scaled) > 9e15) return value;  // beyond exact integers: already at that resolution
  // Integer over a power of ten: the division rounds once, to the double
  // nearest the decimal, which prints back as that decimal.
  const double r = std::round(scaled) / p;
  return r == 0.0 ? 0.0 : r;
}

std::string format_scaled(double value, double scale) { return format_fixed(value, resolution_decimals(scale)); }

std::string format_f32(double value) {
  const auto f = static_cast<float>(value);
  if (std::isnan(f)) return "nan";
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, f);
  if (ec != std::errc()) return "?";
  return std::string(buf, end);
}

bool integral_values(const Entry& e) {
  if (e.type == ValueType::bits || e.type == ValueType::enumeration) return true;
  return e.type != ValueType::f32 && resolution_decimals(e.scale) == 0;
}

std::string set_bit_names(const Entry& e, std::uint32_t code, const std::string& separator) {
  std::string out;
  for (const BitDef& b : e.bits) {
    if ((code >> b.bit) & 1u) out += (out.empty() ? "" : separator) + b.name;
  }
  return out.empty() ? "-" : out;
}

std::string flag_string(const Entry& e, std::uint32_t code) {
  unsigned top = 0;
  for (const BitDef& b : e.bits) top = std::max(top, b.bit + 1);
  std::string out(top, ' ');
  for (const BitDef& b : e.bits) out[b.bit] = ((code >> b.bit) & 1u) ? "0123456789ABCDEF"[b.bit] : '.';
  return out;
}

std::string flag_legend(const Entry& e, int width) {
  std::string out;
  std::string line = e.name + " flags:";
  const std::size_t indent = line.size();
  for (const BitDef& b : e.bits) {
    const std::string item = std::string(" ") + "0123456789ABCDEF"[b.bit] + " " + b.name;
    if (line.size() > indent && static_cast<int>(line.size() + item.size()) > width) {
      out += line + "\n";
      line = std::string(indent, ' ');
    }
    line += item;
  }
  return out + line + "\n";
}

std::string value_text(const Entry& e, const Decoded& d) {
  char buf[24];
  if (e.type == ValueType::bits) {
    std::snprintf(buf, sizeof buf, "0x%04X", d.code & 0xFFFFu);
    return buf;
  }
  if (!d.valid()) return "INVALID(" + std::string(to_string(d.status)) + ")";
  if (e.type == ValueType::enumeration) {
    const EnumValue* v = e.enum_by_value(static_cast<std::uint16_t>(d.code));
    return v ? v->name : std::to_string(d.code);
  }
  if (e.type == ValueType::f32) return format_f32(d.value);
  return format_scaled(d.value, e.scale);
}

double value_number(const Entry& e, const Decoded& d) {
  if (e.type == ValueType::bits) return static_cast<double>(d.code & 0xFFFFu);
  if (!d.valid()) return std::nan("");
  if (e.type == ValueType::enumeration) return static_cast<double>(d.code & 0xFFFFu);
  if (e.type == ValueType::f32) return std::strtod(format_f32(d.value).c_str(), nullptr);
  return round_to_decimals(d.value, resolution_decimals(e.scale));
}

}  // namespace tdh::plc
