#include "tdh/plc/docgen.hpp"

#include "tdh/plc/codec.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <sstream>

namespace tdh::plc {

std::string format_number(double v) {
  char buf[64];
  // Shortest representation that reads back to the same double; plain
  // decimals (0.0001, not 1e-04) in the range PLC people read.
  const double a = v < 0 ? -v : v;
  const bool fixed = a == 0.0 || (a >= 1e-9 && a < 1e12);
  auto [end, ec] = fixed ? std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed)
                         : std::to_chars(buf, buf + sizeof buf, v);
  if (ec != std::errc()) return "?";
  return std::string(buf, end);
}

namespace {

std::string hex16(std::uint32_t v, unsigned digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", static_cast<int>(digits), v);
  return buf;
}

std::string invalid_text(const Entry& e) {
  auto code = e.invalid_code();
  if (!code) return e.type == ValueType::bits ? "-" : "- (counter)";
  return hex16(*code, e.is_32bit() ? 8 : 4);
}

std::string range_text(const Entry& e) {
  if (e.type == ValueType::bits) return "bits";
  if (e.type == ValueType::enumeration) return "enum";
  return format_number(e.min) + " .. " + format_number(e.max);
}

std::string md_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '|') out += "\\|";
    else out += c;
  }
  return out;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += "\"\"";
    else out += c;
  }
  return out + "\"";
}

std::string entry_extra(const Entry& e) {
  std::string note;
  if (e.out_of_range == OutOfRange::saturate) note += " Saturates at the range limits.";
  if (e.initial) note += " At start-up: " + format_number(*e.initial) + ".";
  return note;
}

void block_table(std::ostringstream& os, const RegisterMap& map, Block b) {
  os << "| Address | Ref | Name | Type | Regs | Scale | Unit | Range (SI) | Invalid code | Access | Update | Description |\n";
  os << "|---:|---:|---|---|---:|---:|---|---|---|---|---|---|\n";
  unsigned next = 0;
  for (EntryId id : map.block_entries(b)) {
    const Entry& e = map.entry(id);
    if (b == Block::input && e.address > next) {
      // A gap in the input block: reserved, read as 0 by the whole-block FC04.
      const unsigned last = e.address - 1u;
      const std::string span = next == last ? std::to_string(next) : std::to_string(next) + "-" + std::to_string(last);
      const std::string rspan = next == last ? std::to_string(modicon_reference(b, static_cast<std::uint16_t>(next)))
                                             : std::to_string(modicon_reference(b, static_cast<std::uint16_t>(next))) +
                                                   "-" + std::to_string(modicon_reference(b, static_cast<std::uint16_t>(last)));
      os << "| " << span << " | " << rspan << " | *reserved* | - | " << (last - next + 1) << " | - | - | - | - | R | - | "
         << "Reserved for later entries; reads 0. |\n";
    }
    next = std::max(next, static_cast<unsigned>(e.address + e.word_count()));
    std::string addr = std::to_string(e.address);
    std::string ref = std::to_string(modicon_reference(b, e.address));
    if (e.word_count() == 2) {
      addr += "-" + std::to_string(e.address + 1);
      ref += "-" + std::to_string(modicon_reference(b, e.address) + 1);
    }
    os << "| " << addr << " | " << ref << " | `" << e.name << "` | " << to_string(e.type) << " | " << e.word_count()
       << " | " << format_number(e.scale) << " | " << (e.unit.empty() ? "-" : e.unit) << " | " << range_text(e)
       << " | " << invalid_text(e) << " | " << to_string(e.access) << " | " << md_escape(e.update) << " | "
       << md_escape(e.description + entry_extra(e)) << " |\n";
  }
}

void definitions(std::ostringstream& os, const RegisterMap& map, Block b) {
  for (EntryId id : map.block_entries(b)) {
    const Entry& e = map.entry(id);
    if (e.type == ValueType::bits) {
      os << "\n#### `" << e.name << "` bits (" << (b == Block::input ? "input" : "holding") << " register " << e.address
         << ", " << modicon_reference(b, e.address) << ")\n\n";
      os << "| Bit | Mask | Name | Meaning |\n|---:|---|---|---|\n";
      for (const auto& bit : e.bits) {
        os << "| " << bit.bit << " | " << hex16(1u << bit.bit, 4) << " | `" << bit.name << "` | "
           << md_escape(bit.description) << " |\n";
      }
    } else if (e.type == ValueType::enumeration) {
      os << "\n#### `" << e.name << "` values (" << (b == Block::input ? "input" : "holding") << " register "
         << e.address << ", " << modicon_reference(b, e.address) << ")\n\n";
      os << "| Value | Name | Meaning |\n|---:|---|---|\n";
      for (const auto& v : e.enum_values) {
        os << "| " << v.value << " | `" << v.name << "` | " << md_escape(v.description) << " |\n";
      }
    }
  }
}

std::string ref_of(const RegisterMap& map, const char* name) {
  const Entry* e = map.find(name);
  return e ? std::to_string(e->address) : std::string("?");
}

}  // namespace

std::string render_register_map_markdown(const RegisterMap& map) {
  std::ostringstream os;
  os << "# " << map.title() << " (version " << map.version() << ")\n\n";
  os << "Generated from `config/register_map.yaml` by `tdh-regs gen-docs`; do not edit by hand.\n"
        "A test regenerates this file and fails when it differs from the YAML.\n\n";
  os << "The vision box is the Modbus server (slave, TCP port 1502 by default, or RTU on a serial line, unit id 1\n"
        "by default); the PLC is the client (master) and polls. The same map is served on every transport.\n\n";

  os << "## Conventions\n\n";
  os << "- **Addresses** are 0-based protocol addresses, as sent in the Modbus PDU. The reference column gives the\n"
        "  1-based Modicon notation: input register 0 = 300001, holding register 0 = 400001.\n";
  os << "- **Word order: high word first.** Every 32-bit value (u32, i32, f32) occupies two consecutive registers;\n"
        "  the register at the lower address holds bits 31..16 (\"big-endian word order\", `mbpoll -B`).\n"
        "  Bytes within a register are big-endian as Modbus defines.\n";
  os << "- **Scaling:** SI value = code x scale (metres, radians, seconds). Integers are two's complement.\n";
  os << "- **Encoding** (box side): code = value / scale rounded half away from zero, then clamped to the codes of\n"
        "  the range. A value outside the range is never encoded: the entry carries its invalid code instead,\n"
        "  except entries marked \"Saturates\", which are clamped to the nearest limit (ages, latencies).\n";
  os << "- **Invalid codes:** u16/enum 0xFFFF, i16 0x8000 (-32768), u32 0xFFFFFFFF, i32 0x80000000\n"
        "  (-2147483648), f32 NaN (0x7FC00000). A PLC tests one integer compare; an entry with its invalid code\n"
        "  is unknown and must not be obeyed. Counters (wrapping u16) and bit fields have no invalid code.\n";
  os << "- **Consistency:** each request is answered from one snapshot, swapped whole per published result.\n"
        "  Read the whole input block (addresses 0.." << (map.input_size() - 1) << ", " << map.input_size()
     << " registers) with ONE FC04 request:\n"
        "  a 32-bit value is never torn and the fields of one result always belong together.\n";
  os << "- **Writes** (holding block, FC06 or FC16) are applied all or nothing. 32-bit entries must be written\n"
        "  whole (both registers in one FC16).\n\n";

  os << "## Function codes and exceptions\n\n";
  os << "| Function | Use |\n|---|---|\n";
  os << "| 04 Read Input Registers | the input block (vision -> PLC) |\n";
  os << "| 03 Read Holding Registers | read back the holding block |\n";
  os << "| 06 Write Single Register | one 16-bit holding entry |\n";
  os << "| 16 Write Multiple Registers | holding entries, whole |\n\n";
  os << "| Exception | When |\n|---|---|\n";
  os << "| 01 Illegal function | any other function code; over Modbus TCP, a write (FC06, FC16) from a client whose "
        "address is not in `modbus_tcp.write_clients` |\n";
  os << "| 02 Illegal data address | outside the block, an unmapped register, a read-only entry, half of a 32-bit entry |\n";
  os << "| 03 Illegal data value | quantity outside 1..125 (1..123 for FC16), a value outside its range, its invalid code, an undefined enum value |\n\n";

  os << "**Who may write (Modbus TCP).** When `modbus_tcp.write_clients` lists the PLC's address (addresses or CIDR\n"
        "blocks, set at commissioning: docs/operations.md), FC06 and FC16 from any other client get exception 01 and change\n"
        "nothing; they are counted in `modbus_writes_refused` (input " << ref_of(map, "modbus_writes_refused")
     << ") and logged with the client's address, at most every\n"
        "10 s per address. Reads are answered as usual (with `modbus_tcp.read_clients` set, a client in neither list is\n"
        "closed as it connects, counted in `modbus_connections_refused`). Why 01: nothing is wrong with the address or\n"
        "the value (02 and 03 say that here); the function is not an allowable action for this client, which is what the\n"
        "Modbus specification gives 01 for. A PLC's Modbus block reports 01 as a configuration fault and does not\n"
        "retry it, unlike 06 (busy), and 04 (device failure) would send the integrator looking for a broken box.\n\n";
  os << "## Input registers (vision -> PLC, FC04)\n\n";
  block_table(os, map, Block::input);
  definitions(os, map, Block::input);
  os << "\n## Holding registers (PLC -> vision, FC16 / FC06, read back with FC03)\n\n";
  block_table(os, map, Block::holding);
  definitions(os, map, Block::holding);

  os << "\n## Handshake\n\n";
  os << "**Results.** `result_counter` (input " << ref_of(map, "result_counter")
     << ") increments with every published result; a changed counter is a new result.\n"
        "`results_valid` is set with a valid result and cleared when the result is older than `results_max_age_s`\n"
        "(config/vision.yaml) or when the box has no valid result. Use a result only when `results_valid` is set and\n"
        "`target_in_reach` is set; `data_age` tells how old it was when the snapshot was made.\n\n";
  os << "**Watchdogs.** The PLC changes `plc_heartbeat` (holding " << ref_of(map, "plc_heartbeat")
     << ") every scan; the box sets `plc_link_ok` while it changed within\n"
        "`plc_heartbeat_timeout_s` and echoes the last value in `plc_heartbeat_echo`. The box increments\n"
        "`vision_heartbeat` every `vision_heartbeat_period_s`; the PLC treats a stalled value as \"vision down\".\n\n";
  os << "**Encoder feedback.** Every scan the PLC writes `encoder_theta1`, `encoder_d2`, `encoder_theta3` and an\n"
        "incremented `encoder_counter` in one FC16 (holding " << ref_of(map, "encoder_theta1") << ".."
     << ref_of(map, "encoder_counter")
     << "). The box time-stamps each sample when the write arrives and interpolates\n"
        "the torso angle at each frame's capture time. `encoder_time` (optional) is the PLC's own clock.\n\n";
  os << "**Commands.** 1. Write `command` and `command_param`, and a new `command_seq` (e.g. +1), preferably in one\n"
        "FC16 of holding " << ref_of(map, "command") << ".." << (map.find("command_param") ? map.find("command_param")->address + 1 : 0)
     << ". 2. The box takes the command when `command_seq` changes while `plc_link_ok` is set (the\n"
        "value found when the link comes up is only a baseline, so a stale command is never replayed after a restart).\n"
        "3. It acknowledges with `cmd_ack_seq` = your `command_seq`, `cmd_ack_command`, and `cmd_state`\n"
        "EXECUTING, then COMPLETED or FAILED; or REFUSED at once for an unknown command, a parameter outside the\n"
        "command's range, or a command that does not apply now. `cmd_error` says why. The command is done when\n"
        "`cmd_ack_seq` = `command_seq` and `cmd_state` >= COMPLETED. One command at a time: wait for it before the next.\n\n";
  os << "**Calibration.** CALIB_START (status `calibrating`, `calib_phase` COLLECTING, `calib_samples` and\n"
        "`calib_progress` rise while the robot sweeps the LED tool), CALIB_DONE when the sweep is finished (SOLVING,\n"
        "TESTING, then `calibration_done` with the accuracy figures, or `calibration_failed`), then CALIB_ACCEPT or\n"
        "CALIB_REJECT. CALIB_ABORT stops at any time. A failed or rejected calibration never replaces the active model.\n\n";

  auto addr_of = [&](const char* name, unsigned offset) {
    const Entry* e = map.find(name);
    return e ? std::to_string(e->address + offset) : std::string("?");
  };
  auto a = [&](const char* name, unsigned offset = 0) { return addr_of(name, offset); };
  auto h = [&](const char* name, unsigned offset = 0) { return addr_of(name, offset); };
  auto mask = [&](const char* bit) {
    const Entry* st = map.find("status");
    auto b = st ? st->bit_index(bit) : std::nullopt;
    char buf[16];
    std::snprintf(buf, sizeof buf, "16#%04X", b ? 1u << *b : 0u);
    return std::string(buf);
  };
  auto i32 = [&](const char* name) {
    const Entry* e = map.find(name);
    if (!e) return std::string("?");
    return "DINT_TO_LREAL(DWORD_TO_DINT(SHL(WORD_TO_DWORD(inRegs[" + std::to_string(e->address) +
           "]), 16) OR WORD_TO_DWORD(inRegs[" + std::to_string(e->address + 1) + "]))) * " + format_number(e->scale);
  };
  os << "## Example PLC polling sequence (IEC 61131-3 structured text)\n\n";
  os << "One FC04 of the whole input block per cycle, one FC16 for heartbeat + encoders, commands on demand.\n"
        "`MB_READ_INPUT` / `MB_WRITE_MULTI` stand for the PLC vendor's Modbus client blocks.\n\n";
  os << "```iecst\n";
  os << "VAR\n"
        "    inRegs      : ARRAY[0.." << (map.input_size() - 1) << "] OF WORD;   (* input block, 0-based *)\n"
        "    outRegs     : ARRAY[0..11] OF WORD;  (* holding 0..11 *)\n"
        "    lastCounter : WORD;\n"
        "    heartbeat   : WORD;\n"
        "    encCounter  : WORD;\n"
        "    cmdSeq      : WORD;\n"
        "    grabX_m, grabY_m, theta1Sp_rad, d2Sp_m : LREAL;\n"
        "    resultsValid, inReach, linkOk : BOOL;\n"
        "END_VAR\n\n"
        "(* 1. Read the whole input block in one request: one consistent snapshot. *)\n"
        "MB_READ_INPUT(Unit := 1, Address := 0, Quantity := " << map.input_size() << ", Data := inRegs);\n\n"
        "(* 2. Status bits of input register " << a("status") << ". *)\n"
        "resultsValid := (inRegs[" << a("status") << "] AND " << mask("results_valid") << ") <> 0;\n"
        "inReach      := (inRegs[" << a("status") << "] AND " << mask("target_in_reach") << ") <> 0;\n"
        "linkOk       := (inRegs[" << a("status") << "] AND " << mask("plc_link_ok") << ") <> 0;\n\n"
        "(* 3. A new, valid result: counter changed. i32 = high word first; 16#80000000 = invalid. *)\n"
        "IF resultsValid AND inReach AND inRegs[" << a("result_counter") << "] <> lastCounter THEN\n"
        "    lastCounter := inRegs[" << a("result_counter") << "];\n"
        "    IF NOT (inRegs[" << a("grab_x") << "] = 16#8000 AND inRegs[" << a("grab_x", 1) << "] = 0) THEN\n"
        "        grabX_m := " << i32("grab_x") << ";\n"
        "    END_IF;\n"
        "    grabY_m      := " << i32("grab_y") << ";\n"
        "    theta1Sp_rad := " << i32("setpoint_theta1") << ";\n"
        "    d2Sp_m       := " << i32("setpoint_d2") << ";\n"
        "    (* hand theta1Sp_rad, d2Sp_m to the motion controller *)\n"
        "END_IF;\n\n"
        "(* 4. Heartbeat, command words and encoder feedback: holding 0..11 in one FC16. *)\n"
        "heartbeat := heartbeat + 1;\n"
        "encCounter := encCounter + 1;\n"
        "outRegs[" << h("plc_heartbeat") << "] := heartbeat;\n"
        "outRegs[" << h("command") << "] := 0; outRegs[" << h("command_seq") << "] := cmdSeq;  (* command NONE, seq unchanged *)\n"
        "outRegs[" << h("command_param") << "] := 0; outRegs[" << h("command_param", 1) << "] := 0;\n"
        "(* outRegs[" << h("encoder_theta1") << ".." << h("encoder_theta3", 1) << "]: theta1, d2, theta3 as scaled DINT, high word first *)\n"
        "outRegs[" << h("encoder_counter") << "] := encCounter;\n"
        "MB_WRITE_MULTI(Unit := 1, Address := 0, Quantity := 12, Data := outRegs);\n\n"
        "(* 5. A command, e.g. CALIB_START (1): the next FC16 carries command 1 and cmdSeq + 1;\n"
        "      done when inRegs[" << a("cmd_ack_seq") << "] = cmdSeq AND inRegs[" << a("cmd_state") << "] >= 2 (COMPLETED, FAILED, REFUSED). *)\n";
  os << "```\n";
  return os.str();
}

std::string render_register_tags_csv(const RegisterMap& map) {
  std::ostringstream os;
  os << "tag,block,address,reference,bit,type,registers,scale,unit,min,max,invalid_code,access,update,description\n";
  for (Block b : {Block::input, Block::holding}) {
    for (EntryId id : map.block_entries(b)) {
      const Entry& e = map.entry(id);
      auto inv = e.invalid_code();
      os << e.name << ',' << to_string(b) << ',' << e.address << ',' << modicon_reference(b, e.address) << ",,"
         << to_string(e.type) << ',' << e.word_count() << ',' << format_number(e.scale) << ',' << csv_field(e.unit)
         << ',' << format_number(e.min) << ',' << format_number(e.max) << ','
         << (inv ? hex16(*inv, e.is_32bit() ? 8 : 4) : std::string()) << ',' << to_string(e.access) << ','
         << csv_field(e.update) << ',' << csv_field(e.description) << '\n';
      for (const auto& bit : e.bits) {
        os << e.name << '_' << bit.name << ',' << to_string(b) << ',' << e.address << ','
           << modicon_reference(b, e.address) << ',' << bit.bit << ",bool,1,1,,0,1,," << to_string(e.access) << ','
           << csv_field(e.update) << ',' << csv_field(bit.description) << '\n';
      }
    }
  }
  return os.str();
}

}  // namespace tdh::plc
