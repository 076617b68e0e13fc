#pragma once
// Generated documents of the contract. Both are pure functions of the map so
// that a test can regenerate them and compare byte for byte with docs/.
#include "tdh/plc/register_map.hpp"

#include <string>

namespace tdh::plc {

// docs/register_map.md: conventions (addressing, word order, scaling,
// invalid codes), the tables of both blocks with 0-based addresses and
// 3xxxxx/4xxxxx references, bit and enum definitions, exception codes, the
// handshake and an example polling sequence in IEC 61131-3 structured text.
std::string render_register_map_markdown(const RegisterMap& map);

// docs/register_tags.csv: one row per entry and one per bit, for importing
// PLC tags (comma separated, RFC 4180 quoting, LF line ends).
std::string render_register_tags_csv(const RegisterMap& map);

// Shortest round-trip text of a number ("0.0001", "-10", "4294967.294"): the
// one formatting used by both documents and by tdh-regs.
std::string format_number(double v);

}  // namespace tdh::plc
