// `tdh-regs read [NAME|ADDRESS...]` and `tdh-regs dump`: one request per
// block (so the values shown come from one snapshot of the box), decoded by
// the map.
#include "regs_common.hpp"
#include "subcommand.hpp"
#include "tdh/plc/value_text.hpp"

#include <cstdio>
#include <iostream>

namespace {

using namespace tdh;

struct ReadOptions {
  regs::LinkOptions link;
  std::vector<std::string> names;
  bool csv = false;
};

int run_read(const ReadOptions& o, bool dump) {
  auto map = regs::load_map_or_report(o.link);
  if (!map) return app::kExitUsage;
  std::vector<const plc::Entry*> entries;
  if (dump) {
    for (plc::Block b : {plc::Block::input, plc::Block::holding}) {
      for (plc::EntryId id : map->block_entries(b)) entries.push_back(&map->entry(id));
    }
  } else if (o.names.empty()) {
    for (plc::EntryId id : map->block_entries(plc::Block::input)) entries.push_back(&map->entry(id));
  } else {
    for (const auto& n : o.names) {
      const plc::Entry* e = regs::resolve(*map, n);
      if (!e) {
        std::cerr << "tdh-regs: '" << n << "' is neither an entry name nor a mapped address of " << map->source() << "\n";
        return app::kExitUsage;
      }
      entries.push_back(e);
    }
  }
  bool need[2] = {false, false};
  for (const auto* e : entries) need[e->block == plc::Block::input ? 0 : 1] = true;
  auto conn = regs::connect_or_report(o.link, *map);
  if (!conn) return app::kExitCommError;
  drivers::modbus::Client* client = &conn->client;
  std::vector<std::uint16_t> words[2];
  for (int b = 0; b < 2; ++b) {
    if (!need[b]) continue;
    auto block = b == 0 ? plc::Block::input : plc::Block::holding;
    auto st = regs::read_block(*client, *map, block, words[b]);
    if (!st.ok()) {
      std::cerr << "tdh-regs: reading the " << plc::to_string(block) << " block: " << st.message << "\n";
      return app::kExitCommError;
    }
  }
  auto decoded = [&](const plc::Entry* e) { return regs::decode_in(*e, words[e->block == plc::Block::input ? 0 : 1]); };
  if (o.link.json) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto* e : entries) out.push_back(regs::value_json(*e, decoded(e)));
    std::cout << out.dump(2) << "\n";
  } else if (o.csv) {
    // Bit fields: the set bit names joined by '|', so the row keeps its columns.
    std::cout << "block,address,reference,name,value,unit,raw,valid\n";
    for (const auto* e : entries) {
      auto d = decoded(e);
      const std::string v = e->type == plc::ValueType::bits ? plc::set_bit_names(*e, d.code, "|") : plc::value_text(*e, d);
      std::cout << plc::to_string(e->block) << ',' << e->address << ',' << plc::modicon_reference(e->block, e->address)
                << ',' << e->name << ',' << v << ',' << e->unit << ',' << regs::raw_text(*e, d) << ','
                << (d.valid() ? 1 : 0) << '\n';
    }
  } else {
    // Bit fields: the code on the entry's row, then one row per bit.
    std::printf("%-8s %5s  %-20s %-21s %-4s %s\n", "block", "addr", "name", "value", "unit", "raw");
    for (const auto* e : entries) {
      auto d = decoded(e);
      std::printf("%-8s %5u  %-20s %-21s %-4s %s\n", std::string(plc::to_string(e->block)).c_str(), e->address,
                  e->name.c_str(), plc::value_text(*e, d).c_str(), e->unit.empty() ? "-" : e->unit.c_str(),
                  regs::raw_text(*e, d).c_str());
      if (e->type != plc::ValueType::bits) continue;
      for (const plc::BitDef& b : e->bits) {
        std::printf("%-8s %5s    %-18s %-21s %-4s bit %u\n", "", "", b.name.c_str(), ((d.code >> b.bit) & 1u) ? "1" : "0",
                    "-", b.bit);
      }
    }
  }
  return app::kExitOk;
}

const app::Subcommand read_reg{
    "read", "Read entries by name or address (default: the whole input block)", [](CLI::App& sub) {
      auto o = std::make_shared<ReadOptions>();
      regs::add_link_options(sub, o->link);
      sub.add_option("names", o->names, "Entry names or addresses (12, 300013, 400006, h5)");
      return [o] { return run_read(*o, false); };
    }};

const app::Subcommand dump_reg{"dump", "Read both blocks whole and print every entry", [](CLI::App& sub) {
                                 auto o = std::make_shared<ReadOptions>();
                                 regs::add_link_options(sub, o->link);
                                 sub.add_flag("--csv", o->csv, "Print CSV");
                                 return [o] { return run_read(*o, true); };
                               }};

}  // namespace
