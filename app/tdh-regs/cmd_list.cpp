// `tdh-regs list`: the map as the box serves it (no connection needed).
#include "regs_common.hpp"
#include "subcommand.hpp"
#include "tdh/plc/docgen.hpp"

#include <cstdio>
#include <iostream>

namespace {

int run_list(const tdh::regs::LinkOptions& o) {
  using namespace tdh;
  auto map = regs::load_map_or_report(o);
  if (!map) return app::kExitUsage;
  if (o.json) {
    nlohmann::json out = nlohmann::json::array();
    for (plc::Block b : {plc::Block::input, plc::Block::holding}) {
      for (plc::EntryId id : map->block_entries(b)) {
        const plc::Entry& e = map->entry(id);
        out.push_back({{"name", e.name},
                       {"block", std::string(plc::to_string(b))},
                       {"address", e.address},
                       {"reference", plc::modicon_reference(b, e.address)},
                       {"type", std::string(plc::to_string(e.type))},
                       {"registers", e.word_count()},
                       {"scale", e.scale},
                       {"unit", e.unit},
                       {"min", e.min},
                       {"max", e.max},
                       {"access", std::string(plc::to_string(e.access))},
                       {"update", e.update}});
      }
    }
    std::cout << out.dump(2) << "\n";
    return app::kExitOk;
  }
  std::printf("%-8s %5s %7s  %-20s %-5s %9s %-4s %-26s %-3s %s\n", "block", "addr", "ref", "name", "type", "scale",
              "unit", "range", "acc", "update");
  for (plc::Block b : {plc::Block::input, plc::Block::holding}) {
    for (plc::EntryId id : map->block_entries(b)) {
      const plc::Entry& e = map->entry(id);
      std::string range = e.type == plc::ValueType::bits          ? "bits"
                          : e.type == plc::ValueType::enumeration ? "enum"
                                                                  : plc::format_number(e.min) + " .. " + plc::format_number(e.max);
      std::printf("%-8s %5u %7u  %-20s %-5s %9s %-4s %-26s %-3s %s\n", std::string(plc::to_string(b)).c_str(),
                  e.address, plc::modicon_reference(b, e.address), e.name.c_str(),
                  std::string(plc::to_string(e.type)).c_str(), plc::format_number(e.scale).c_str(),
                  e.unit.empty() ? "-" : e.unit.c_str(), range.c_str(), std::string(plc::to_string(e.access)).c_str(),
                  e.update.c_str());
    }
  }
  return app::kExitOk;
}

const tdh::app::Subcommand reg{"list", "List the register map", [](CLI::App& sub) {
                                 auto o = std::make_shared<tdh::regs::LinkOptions>();
                                 tdh::regs::add_map_option(sub, *o);
                                 sub.add_flag("--json", o->json, "Print JSON");
                                 return [o] { return run_list(*o); };
                               }};

}  // namespace
