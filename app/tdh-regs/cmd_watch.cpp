// `tdh-regs watch [NAME...]`: a live table redrawn in place (VT100 cursor
// home + clear, which every terminal emulator and tmux understand) with the
// value, unit, age since it last changed, observed change rate and the
// map's update rate. --plain prints successive tables instead.
#include "regs_common.hpp"
#include "subcommand.hpp"

#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

namespace {

using namespace tdh;

struct WatchOptions {
  regs::LinkOptions link;
  std::vector<std::string> names;
  double interval_s = 0.2;
  int count = 0;  // 0: until interrupted
  bool plain = false;
};

struct Track {
  std::uint32_t code = 0;
  bool seen = false;
  double changed_s = 0.0;
  double first_s = 0.0;
  std::uint64_t changes = 0;
};

int run_watch(const WatchOptions& o) {
  auto map = regs::load_map_or_report(o.link);
  if (!map) return app::kExitUsage;
  std::vector<const plc::Entry*> entries;
  if (o.names.empty()) {
    for (plc::EntryId id : map->block_entries(plc::Block::input)) entries.push_back(&map->entry(id));
  } else {
    for (const auto& n : o.names) {
      const plc::Entry* e = regs::resolve(*map, n);
      if (!e) {
        std::cerr << "tdh-regs: '" << n << "' is neither an entry name nor a mapped address\n";
        return app::kExitUsage;
      }
      entries.push_back(e);
    }
  }
  bool need_holding = false;
  for (const auto* e : entries) need_holding |= e->block == plc::Block::holding;
  auto client = regs::connect_or_report(o.link);
  if (!client) return app::kExitCommError;

  std::vector<Track> tracks(entries.size());
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::uint16_t> words[2];
  int failures = 0;
  for (int round = 0; o.count == 0 || round < o.count; ++round) {
    const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    auto st = regs::read_block(*client, *map, plc::Block::input, words[0]);
    if (st.ok() && need_holding) st = regs::read_block(*client, *map, plc::Block::holding, words[1]);
    std::string out = o.plain ? "\n" : "\033[H\033[J";
    char line[256];
    std::snprintf(line, sizeof line, "tdh-regs watch  %s  t=%.1f s  %s\n",
                  o.link.rtu.empty() ? (o.link.tcp.empty() ? "127.0.0.1:1502" : o.link.tcp.c_str()) : o.link.rtu.c_str(),
                  now, st.ok() ? "link ok" : ("LINK ERROR: " + st.message).c_str());
    out += line;
    std::snprintf(line, sizeof line, "%-20s %-28s %-4s %8s %8s  %s\n", "name", "value", "unit", "age_s", "rate_hz",
                  "update");
    out += line;
    if (!st.ok()) {
      ++failures;
    } else {
      for (std::size_t i = 0; i < entries.size(); ++i) {
        const plc::Entry* e = entries[i];
        const auto& w = words[e->block == plc::Block::input ? 0 : 1];
        plc::Decoded d = plc::decode(*e, std::span<const std::uint16_t>(w).subspan(e->address, e->word_count()));
        Track& t = tracks[i];
        if (!t.seen) {
          t = {d.code, true, now, now, 0};
        } else if (d.code != t.code) {
          t.code = d.code;
          t.changed_s = now;
          ++t.changes;
        }
        const double span = now - t.first_s;
        char rate[16] = "-";
        if (span > 0.5 && t.changes > 0) std::snprintf(rate, sizeof rate, "%.1f", static_cast<double>(t.changes) / span);
        std::snprintf(line, sizeof line, "%-20s %-28s %-4s %8.1f %8s  %s\n", e->name.c_str(),
                      regs::value_text(*e, d).c_str(), e->unit.empty() ? "-" : e->unit.c_str(), now - t.changed_s, rate,
                      e->update.c_str());
        out += line;
      }
    }
    std::fwrite(out.data(), 1, out.size(), stdout);
    std::fflush(stdout);
    if (!st.ok()) {
      // Reconnect on the next round; the table shows the error meanwhile.
      client->close();
      client->connect();
    }
    if (o.count == 0 || round + 1 < o.count) {
      std::this_thread::sleep_for(std::chrono::duration<double>(o.interval_s));
    }
  }
  return failures == o.count && o.count > 0 ? app::kExitCommError : app::kExitOk;
}

const app::Subcommand reg{"watch", "Live table of entries (default: the input block)", [](CLI::App& sub) {
                            auto o = std::make_shared<WatchOptions>();
                            regs::add_link_options(sub, o->link, false);
                            sub.add_option("names", o->names, "Entry names or addresses");
                            sub.add_option("--interval", o->interval_s, "Refresh period in seconds")
                                ->check(CLI::Range(0.02, 60.0))
                                ->capture_default_str();
                            sub.add_option("--count", o->count, "Stop after N refreshes (0: run until Ctrl-C)");
                            sub.add_flag("--plain", o->plain, "Print successive tables instead of redrawing");
                            return [o] { return run_watch(*o); };
                          }};

}  // namespace
