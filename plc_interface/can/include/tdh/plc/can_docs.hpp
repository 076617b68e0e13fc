#pragma once
// Documents generated from the CAN map: docs/register_map.dbc (the CAN
// contract for PLC engineering tools) and docs/register_map_can.md (the CAN
// tables). Deterministic text, so a test can regenerate and compare the
// checked-in files byte for byte.
#include "tdh/plc/can_map.hpp"

#include <string>

namespace tdh::plc {

// Node names used in the DBC: the box and the PLC.
inline constexpr const char* kDbcVisionNode = "VISION";
inline constexpr const char* kDbcPlcNode = "PLC";

std::string generate_dbc(const CanMap& map);
std::string generate_can_markdown(const CanMap& map);
// Shortest fixed-point text of a number that reads back to the same double
// ("0.0005", "-10", "500000"); used for scales, offsets and ranges.
std::string format_dbc_number(double v);
// "0x180" style (upper-case hex digits).
std::string format_can_id(std::uint32_t id);

}  // namespace tdh::plc
