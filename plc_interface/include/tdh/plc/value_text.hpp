#pragma once
// How the tools print a decoded register value: at the resolution the
// contract gives it, never with the binary noise of code * scale
// (0.18100000000000002 m for code 1810 at 0.0001 m).
//  - a scaled integer prints with the decimals of its scale (0.0001 -> 4,
//    0.00001 -> 5, 0.5 -> 1, 1 -> 0), so every code has exactly one text;
//  - an f32 mirror prints the shortest text that reads back to the same
//    32-bit float (0.181, not 0.18099999427795410);
//  - enum entries print their value name, bit fields their code in hex;
//  - a refused code prints INVALID(<codec status>).
// JSON carries the same numbers as numbers (value_number). tdh-regs on Modbus
// and on CAN and the generated documents share these rules.
#include "tdh/plc/codec.hpp"
#include "tdh/plc/register_map.hpp"

#include <cstdint>
#include <string>

namespace tdh::plc {

// Decimals that print every multiple of `scale` exactly: the smallest d with
// scale * 10^d an integer (at most 12; a scale that is no decimal fraction,
// such as 1/3, gets one digit more than its order of magnitude).
int resolution_decimals(double scale);

// `value` with `decimals` decimals, rounded half away from zero; never "-0.00".
std::string format_fixed(double value, int decimals);
// `value` rounded to `decimals` decimals, as the double nearest that decimal.
double round_to_decimals(double value, int decimals);

// A value of a scaled integer of resolution `scale` (a register entry or a
// CAN signal with its own scale).
std::string format_scaled(double value, double scale);
// The shortest text that reads back to the same float (the value is a float
// widened to double, as the f32 codec decodes it).
std::string format_f32(double value);

// Text of a decoded entry by the rules above.
std::string value_text(const Entry& e, const Decoded& d);
// The number JSON carries for it: rounded to the resolution, f32 as the
// double nearest its shortest text; NaN for a refused code (JSON null).
// Bit fields and enums: their code.
double value_number(const Entry& e, const Decoded& d);
// Whether the entry's values are whole numbers (JSON integers): scale 1
// integers, bit fields, enums.
bool integral_values(const Entry& e);

// Names of the set bits of a bit field, joined by `separator` ("-" if none).
std::string set_bit_names(const Entry& e, std::uint32_t code, const std::string& separator);
// Fixed-width flag string of a bit field: one character per bit from bit 0
// up to the highest defined bit, the bit's number in hex when set and '.'
// when clear ("01..4" = bits 0, 1 and 4 set). Undefined positions print ' '.
std::string flag_string(const Entry& e, std::uint32_t code);
// The legend of those flags, "status flags: 0 online 1 results_valid ...",
// wrapped at `width` columns, each line ending in '\n'.
std::string flag_legend(const Entry& e, int width);

}  // namespace tdh::plc
