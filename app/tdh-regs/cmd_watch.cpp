// `tdh-regs watch [NAME...]`: a live table of entries, 100 columns wide at
// most, with the value at its resolution, the unit, the age since it last
// changed, the observed change rate and the map's update rate.
//  - On a terminal the table is redrawn in place (VT100 cursor home + clear,
//    which every terminal emulator and tmux understand) and a value that
//    changed within the last second is shown in reverse video. Piped (or with
//    --plain) the tables follow each other with no escape codes.
//  - Bit fields take one fixed-width flag string (bit n shows its hex digit
//    when set, '.' when clear) with a legend under the table, so a row never
//    grows with the bits that are set; --bit-rows gives one row per bit.
//  - --log FILE.csv records every refresh as one row with its time, for
//    trending later (one column per entry, one per bit).
#include "regs_common.hpp"
#include "subcommand.hpp"
#include "tdh/plc/value_text.hpp"

#include <array>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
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
  bool bit_rows = false;
  std::string log_file;
};

struct Track {
  std::uint32_t code = 0;
  bool seen = false;
  double changed_s = 0.0;
  double first_s = 0.0;
  std::uint64_t changes = 0;
  std::array<double, 16> bit_changed_s{};  // bit fields: when each bit last changed
};

// The screen: at most kWidth columns, whatever the map holds.
constexpr int kWidth = 100;
constexpr int kNameW = 20;
constexpr int kValueW = 21;  // "INVALID(out_of_range)"
constexpr int kUnitW = 4;
constexpr int kUpdateW = kWidth - (kNameW + 1 + kValueW + 1 + kUnitW + 1 + 7 + 1 + 7 + 2);
constexpr double kHighlightS = 1.0;

std::string fit(const std::string& s, int width) {
  if (static_cast<int>(s.size()) <= width) return s;
  return s.substr(0, static_cast<std::size_t>(width - 2)) + "..";
}

std::string pad(const std::string& s, int width) {
  std::string t = fit(s, width);
  return t + std::string(static_cast<std::size_t>(width) - t.size(), ' ');
}

// One table row; the value field is highlighted as a whole so the columns
// stay where they are.
std::string row(const std::string& name, const std::string& value, bool highlight, const std::string& unit,
                const std::string& age, const std::string& rate, const std::string& update) {
  char tail[64];
  std::snprintf(tail, sizeof tail, " %-*s %7s %7s  ", kUnitW, fit(unit, kUnitW).c_str(), age.c_str(), rate.c_str());
  std::string v = pad(value, kValueW);
  if (highlight) v = "\033[7m" + v + "\033[0m";
  std::string line = pad(name, kNameW) + " " + v + tail + fit(update, kUpdateW);
  while (!line.empty() && line.back() == ' ') line.pop_back();
  return line + "\n";
}

std::string utc_now_text() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return buf;
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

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
        std::cerr << "tdh-regs: '" << n << "' is neither an entry name nor a mapped address of " << map->source()
                  << "\n";
        return app::kExitUsage;
      }
      entries.push_back(e);
    }
  }
  std::ofstream log;
  if (!o.log_file.empty()) {
    log.open(o.log_file, std::ios::out | std::ios::trunc);
    if (!log) {
      std::cerr << "tdh-regs: --log " << o.log_file << ": cannot open for writing\n";
      return app::kExitUsage;
    }
    // Invalid values are empty cells, so that trending tools read gaps.
    log << "time_utc,t_s,link";
    for (const auto* e : entries) {
      log << ',' << csv_cell(e->name + (e->unit.empty() ? "" : " [" + e->unit + "]"));
      if (e->type == plc::ValueType::bits) {
        for (const plc::BitDef& b : e->bits) log << ',' << csv_cell(e->name + "." + b.name);
      }
    }
    log << '\n' << std::flush;
  }
  bool need_holding = false;
  for (const auto* e : entries) need_holding |= e->block == plc::Block::holding;
  auto conn = regs::connect_or_report(o.link, *map);
  if (!conn) return app::kExitCommError;
  drivers::modbus::Client& client = conn->client;
  const bool tty = regs::stdout_is_tty();
  const bool redraw = tty && !o.plain;
  std::string version_note;
  if (!conn->version.match()) {
    version_note = conn->version.read_ok && conn->version.valid
                       ? "  MAP MISMATCH: box v" + std::to_string(conn->version.box) + ", local v" +
                             std::to_string(conn->version.local)
                       : "  MAP VERSION UNKNOWN";
  }

  std::vector<Track> tracks(entries.size());
  const auto t0 = std::chrono::steady_clock::now();
  auto next = t0;
  std::vector<std::uint16_t> words[2];
  int failures = 0;
  for (int round = 0; o.count == 0 || round < o.count; ++round) {
    const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    auto st = regs::read_block(client, *map, plc::Block::input, words[0]);
    if (st.ok() && need_holding) st = regs::read_block(client, *map, plc::Block::holding, words[1]);
    std::string out = redraw ? "\033[H\033[J" : (round == 0 ? "" : "\n");
    char line[256];
    std::snprintf(line, sizeof line, "tdh-regs watch  %s  t=%.1f s  ", regs::peer_text(o.link).c_str(), now);
    out += fit(line + (st.ok() ? std::string("link ok") : "LINK ERROR: " + st.message) + version_note, kWidth) + "\n";
    out += row("name", "value", false, "unit", "age_s", "chg_hz", "update");
    std::string legends;
    std::string log_row;
    if (log.is_open()) log_row = utc_now_text() + "," + plc::format_fixed(now, 3) + "," + (st.ok() ? "ok" : "error");
    if (!st.ok()) {
      ++failures;
      for (const auto* e : entries) {
        log_row += ",";
        if (e->type == plc::ValueType::bits) log_row += std::string(e->bits.size(), ',');
      }
    } else {
      for (std::size_t i = 0; i < entries.size(); ++i) {
        const plc::Entry* e = entries[i];
        const plc::Decoded d = regs::decode_in(*e, words[e->block == plc::Block::input ? 0 : 1]);
        Track& t = tracks[i];
        const bool first = !t.seen;
        if (first) {
          t = {d.code, true, now, now, 0, {}};
          t.bit_changed_s.fill(-1e9);
        } else if (d.code != t.code) {
          for (unsigned b = 0; b < 16; ++b) {
            if (((t.code ^ d.code) >> b) & 1u) t.bit_changed_s[b] = now;
          }
          t.code = d.code;
          t.changed_s = now;
          ++t.changes;
        }
        const bool hot = tty && !first && t.changes > 0 && now - t.changed_s < kHighlightS;
        const double span = now - t.first_s;
        char age[16];
        char rate[16] = "-";
        std::snprintf(age, sizeof age, "%.1f", now - t.changed_s);
        if (span > 0.5 && t.changes > 0) std::snprintf(rate, sizeof rate, "%.1f", static_cast<double>(t.changes) / span);
        const std::string unit = e->unit.empty() ? "-" : e->unit;
        if (e->type == plc::ValueType::bits && o.bit_rows) {
          out += row(e->name, plc::value_text(*e, d), hot, unit, age, rate, e->update);
          for (const plc::BitDef& b : e->bits) {
            const bool set = (d.code >> b.bit) & 1u;
            const bool bit_hot = tty && now - t.bit_changed_s[b.bit] < kHighlightS;
            out += row("  " + b.name, set ? "1" : "0", bit_hot, "-", "", "", "bit " + std::to_string(b.bit));
          }
        } else if (e->type == plc::ValueType::bits) {
          out += row(e->name, plc::flag_string(*e, d.code), hot, unit, age, rate, e->update);
          legends += plc::flag_legend(*e, kWidth);
        } else {
          out += row(e->name, plc::value_text(*e, d), hot, unit, age, rate, e->update);
        }
        if (log.is_open()) {
          log_row += ",";
          if (e->type == plc::ValueType::bits) {
            log_row += plc::value_text(*e, d);
            for (const plc::BitDef& b : e->bits) log_row += ((d.code >> b.bit) & 1u) ? ",1" : ",0";
          } else if (d.valid()) {
            log_row += csv_cell(plc::value_text(*e, d));
          }
        }
      }
    }
    out += legends;
    std::fwrite(out.data(), 1, out.size(), stdout);
    std::fflush(stdout);
    if (log.is_open()) {
      log << log_row << '\n' << std::flush;
      if (!log) {
        std::cerr << "tdh-regs: --log " << o.log_file << ": write failed\n";
        return app::kExitUsage;
      }
    }
    if (!st.ok()) {
      // Reconnect on the next round; the table shows the error meanwhile.
      client.close();
      client.connect();
    }
    if (o.count == 0 || round + 1 < o.count) {
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(o.interval_s));
      const auto now_tp = std::chrono::steady_clock::now();
      if (next < now_tp) next = now_tp;  // a slow link: no burst of catch-up reads
      std::this_thread::sleep_until(next);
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
                            sub.add_flag("--bit-rows", o->bit_rows, "One row per bit of a bit field instead of flags");
                            sub.add_option("--log", o->log_file,
                                           "Record every refresh to this CSV file (time, then one column per entry and bit)");
                            return [o] { return run_watch(*o); };
                          }};

}  // namespace
