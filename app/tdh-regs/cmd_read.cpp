// `tdh-regs read [NAME|ADDRESS...]` and `tdh-regs dump`: one request per
// block (so the values shown come from one snapshot of the box), decoded by
// the map.
#include "regs_common.hpp"
#include "subcommand.hpp"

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
        std::cerr << "tdh-regs: '" << n << "' is neither an entry name nor a mapped address of " << o.link.map_file << "\n";
        return app::kExitUsage;
      }
      entries.push_back(e);
    }
  }
  bool need[2] = {false, false};
  for (const auto* e : entries) need[e->block == plc::Block::input ? 0 : 1] = true;
  auto client = regs::connect_or_report(o.link);
  if (!client) return app::kExitCommError;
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
  auto decoded = [&](const plc::Entry* e) {
    const auto& w = words[e->block == plc::Block::input ? 0 : 1];
    return plc::decode(*e, std::span<const std::uint16_t>(w).subspan(e->address, e->word_count()));
  };
  if (o.link.json) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto* e : entries) out.push_back(regs::value_json(*e, decoded(e)));
    std::cout << out.dump(2) << "\n";
  } else if (o.csv) {
    std::cout << "block,address,reference,name,value,unit,raw,valid\n";
    for (const auto* e : entries) {
      auto d = decoded(e);
      std::cout << plc::to_string(e->block) << ',' << e->address << ',' << plc::modicon_reference(e->block, e->address)
                << ',' << e->name << ',' << regs::value_text(*e, d) << ',' << e->unit << ',' << regs::raw_text(*e, d)
                << ',' << (d.valid() ? 1 : 0) << '\n';
    }
  } else {
    std::printf("%-8s %5s  %-20s %-28s %-4s %s\n", "block", "addr", "name", "value", "unit", "raw");
    for (const auto* e : entries) {
      auto d = decoded(e);
      std::printf("%-8s %5u  %-20s %-28s %-4s %s\n", std::string(plc::to_string(e->block)).c_str(), e->address,
                  e->name.c_str(), regs::value_text(*e, d).c_str(), e->unit.empty() ? "-" : e->unit.c_str(),
                  regs::raw_text(*e, d).c_str());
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
