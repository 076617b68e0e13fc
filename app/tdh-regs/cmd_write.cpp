// `tdh-regs write NAME VALUE`: checked against the map before anything is
// sent (read-only entries and values outside the range are refused, exit 2);
// --no-check sends the value anyway to exercise the box's own checks.
// A box whose map_version differs from the local map's is not written to
// (the address or the scale may mean something else there), exit 2;
// --force writes anyway.
#include "regs_common.hpp"
#include "subcommand.hpp"

#include <cmath>
#include <iostream>

namespace {

using namespace tdh;

struct WriteOptions {
  regs::LinkOptions link;
  std::string name;
  std::string value;
  bool no_check = false;
};

int run_write(const WriteOptions& o) {
  auto map = regs::load_map_or_report(o.link);
  if (!map) return app::kExitUsage;
  const plc::Entry* e = regs::resolve(*map, o.name);
  if (!e) {
    std::cerr << "tdh-regs: no entry '" << o.name << "' in " << map->source() << "\n";
    return app::kExitUsage;
  }
  if (!o.no_check && (e->block != plc::Block::holding || !e->writable())) {
    std::cerr << "tdh-regs: '" << e->name << "' is read-only (" << plc::to_string(e->block) << " register)\n";
    return app::kExitUsage;
  }
  double v = std::nan("");
  if (const auto* ev = e->enum_by_name(o.value)) {
    v = ev->value;
  } else {
    try {
      std::size_t used = 0;
      v = std::stod(o.value, &used);
      if (used != o.value.size()) throw std::invalid_argument("trailing characters");
    } catch (const std::exception&) {
      std::cerr << "tdh-regs: '" << o.value << "' is not a number" << (e->enum_values.empty() ? "" : " nor a value name")
                << " for '" << e->name << "'\n";
      return app::kExitUsage;
    }
  }
  plc::Encoded enc = plc::encode(*e, v);
  if (!o.no_check && enc.status != plc::CodecStatus::ok) {
    std::cerr << "tdh-regs: " << o.value << " for '" << e->name << "' is " << plc::to_string(enc.status) << " (range "
              << e->min << " .. " << e->max << (e->unit.empty() ? "" : " " + e->unit) << ")\n";
    return app::kExitUsage;
  }
  if (o.no_check && enc.status != plc::CodecStatus::ok && e->type != plc::ValueType::f32) {
    // Send the raw code the value would have without the range check.
    auto code = static_cast<std::int64_t>(std::llround(v / e->scale));
    enc.words = e->is_32bit() ? plc::split_words(static_cast<std::uint32_t>(code))
                              : std::array<std::uint16_t, 2>{static_cast<std::uint16_t>(code), 0};
  }
  auto conn = regs::connect_or_report(o.link, *map);
  if (!conn) return app::kExitCommError;
  if (!conn->version.match()) {
    if (!o.link.force) {
      std::cerr << "tdh-regs: write of '" << e->name << "' refused: the register maps differ (see the warning)\n";
      return app::kExitUsage;
    }
    std::cerr << "tdh-regs: --force: writing '" << e->name << "' although the register maps differ\n";
  }
  drivers::modbus::Client* client = &conn->client;
  drivers::modbus::Status st =
      e->word_count() == 1 ? client->write_register(e->address, enc.words[0])
                           : client->write_registers(e->address, std::span<const std::uint16_t>(enc.words.data(), 2));
  if (st.kind == drivers::modbus::Status::Kind::exception) {
    std::cerr << "tdh-regs: the box refused the write of '" << e->name << "': exception " << st.exception << " ("
              << st.message << ")";
    // A mapped, writable entry gets 01 only from the box's access control.
    if (st.exception == 1) std::cerr << ": this host is not in the box's modbus_tcp.write_clients";
    std::cerr << "\n";
    return app::kExitUsage;
  }
  if (!st.ok()) {
    std::cerr << "tdh-regs: write '" << e->name << "': " << st.message << "\n";
    return app::kExitCommError;
  }
  return app::kExitOk;
}

const app::Subcommand reg{"write", "Write one holding entry by name in SI units (enum values by name)",
                          [](CLI::App& sub) {
                            auto o = std::make_shared<WriteOptions>();
                            regs::add_link_options(sub, o->link, false);
                            sub.add_option("name", o->name, "Entry name or address")->required();
                            sub.add_option("value", o->value, "Value in SI units, or an enum value name")->required();
                            sub.add_flag("--no-check", o->no_check, "Send even if the map refuses it (tests the box)");
                            sub.add_flag("--force", o->link.force,
                                         "Write although the box's map_version differs from the local map's");
                            return [o] { return run_write(*o); };
                          }};

}  // namespace
