#pragma once
// The CAN side of the PLC contract: the `can:` section of
// config/register_map.yaml. Each CAN signal carries one register-map entry
// (same name, same SI unit), so a value means the same on Modbus and on CAN.
//
// Bit numbering follows the DBC convention, so the YAML and the generated
// docs/register_map.dbc use the same numbers:
//  - bit n of the payload is bit (n % 8) of byte (n / 8), bit 0 = LSB;
//  - intel (little endian, DBC @1): start_bit is the signal's LSB;
//  - motorola (big endian, DBC @0): start_bit is the signal's MSB, and the
//    signal continues into the following bytes.
// physical value = raw * scale + offset. Every scaled or enum signal has an
// invalid raw code (unsigned: all ones; signed: the most negative value), sent
// when the register value is invalid and refused when received. Counters
// (entries with wraps) carry their low `length` bits and have none.
//
//   auto map = tdh::plc::load_register_map("config/register_map.yaml");
//   auto can = tdh::plc::load_can_map("config/register_map.yaml", map);
//   const CanFrameDef* f = can->find_id(0x110, false);
#include "tdh/plc/register_map.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace tdh::config {
class YamlReader;
}

namespace tdh::plc {

enum class ByteOrder : std::uint8_t { intel, motorola };
// tx: vision -> PLC (the box sends); rx: PLC -> vision (the box receives).
enum class CanDirection : std::uint8_t { tx, rx };
std::string_view to_string(ByteOrder b);     // "intel", "motorola"
std::string_view to_string(CanDirection d);  // "tx", "rx"

// How a signal's raw value relates to its register entry.
enum class SignalKind : std::uint8_t {
  scaled,   // physical = raw * scale + offset
  code,     // bit field or enum: raw = the register code
  counter,  // wrapping counter: raw = low `length` bits of the code
};

struct CanSignal {
  std::string name;  // = register entry name
  EntryId entry = 0;
  const Entry* register_entry = nullptr;  // into CanMap::registers(), set at load
  SignalKind kind = SignalKind::scaled;
  unsigned start_bit = 0;
  unsigned length = 0;  // bits, 1..32
  ByteOrder byte_order = ByteOrder::intel;
  bool is_signed = false;
  double scale = 1.0;
  double offset = 0.0;
  std::string unit;
  double min = 0.0;  // physical range, inclusive
  double max = 0.0;
  std::string description;

  // Derived at load time.
  std::int64_t raw_min = 0;  // raw codes of [min, max]
  std::int64_t raw_max = 0;
  std::optional<std::uint64_t> invalid_raw;  // as the length-bit pattern
  std::uint64_t payload_mask = 0;  // occupied payload bits (bit n = DBC bit n)
  unsigned shift = 0;  // LSB position in the little-endian (intel) or big-endian (motorola) 64-bit word
  std::uint64_t value_mask = 0;  // (1 << length) - 1
};

struct CanFrameDef {
  std::string name;
  std::uint32_t id = 0;
  bool extended = false;  // 29-bit identifier
  std::uint8_t dlc = 8;
  CanDirection direction = CanDirection::tx;
  // tx: the frame is sent every period_s. rx: the period the PLC sends at
  // (0 = on event), for the documents; the link itself is judged by the
  // handshake's PLC-heartbeat watchdog, as on Modbus.
  double period_s = 0.0;
  // tx: entries whose change also sends the frame at once (new result, new
  // command acknowledgement), besides the period.
  std::vector<EntryId> send_on_change;
  std::string description;
  std::vector<CanSignal> signals;
};

class CanMap {
 public:
  // Validates (see load_can_map) and indexes; throws config::ConfigError.
  CanMap(std::shared_ptr<const RegisterMap> registers, std::vector<CanFrameDef> frames, std::uint32_t bitrate,
         std::string source);

  const RegisterMap& registers() const { return *registers_; }
  const std::shared_ptr<const RegisterMap>& registers_ptr() const { return registers_; }
  const std::vector<CanFrameDef>& frames() const { return frames_; }
  const CanFrameDef* find(std::string_view frame_name) const;
  const CanFrameDef* find_id(std::uint32_t id, bool extended) const;
  std::uint32_t bitrate() const { return bitrate_; }
  const std::string& source() const { return source_; }

 private:
  std::shared_ptr<const RegisterMap> registers_;
  std::vector<CanFrameDef> frames_;
  std::uint32_t bitrate_ = 0;
  std::string source_;
};

// Loads the `can` section of the register-map file. Validation at load, each
// error naming the file, the frame and the signal: duplicate frame names or
// IDs, IDs beyond 11 (29) bits, DLC beyond 8, signals beyond the DLC,
// overlapping signals, lengths that cannot hold the signal's range (or whose
// invalid code falls inside it), names that are not register entries, tx
// signals on holding entries or rx signals on read-only ones, units that differ
// from the entry's, ranges outside the entry's.
std::shared_ptr<const CanMap> load_can_map(const std::string& file, std::shared_ptr<const RegisterMap> registers);
std::shared_ptr<const CanMap> parse_can_map(const std::string& yaml_text, const std::string& name,
                                            std::shared_ptr<const RegisterMap> registers);
std::shared_ptr<const CanMap> parse_can_map(const config::YamlReader& root,
                                            std::shared_ptr<const RegisterMap> registers);

}  // namespace tdh::plc
