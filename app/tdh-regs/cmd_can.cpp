// `tdh-regs can ...`: the CAN side of the register inspector.
//   can watch --iface can0 [--json] [--count N] [--duration S] [--interval S]
//       decodes every frame by the CAN map: value, unit, age, rate. Text mode
//       prints a table every interval; --json prints one object per frame.
//   can send FRAME SIGNAL=VALUE... [--iface can0] [--dry-run] [--json] [--force] [--timeout S]
//       encodes one frame (values in SI units or enum names; signals left out
//       carry their invalid code, counters 0) and sends it, once the box's
//       heartbeat frame has shown the same map_version as the local map (a
//       frame laid out by another version may mean something else to the
//       box); --force sends anyway, as `tdh-regs write --force` does.
//   can frames [--json]       the frames and signals of the map.
//   can docs --out docs/      writes register_map.dbc and register_map_can.md.
// Exit 0 ok, 1 CAN link error, 2 usage or validation error, or a send refused
// because the box's map_version differs or was not heard.
#include "regs_common.hpp"
#include "subcommand.hpp"
#include "tdh/config/atomic_file.hpp"
#include "tdh/config/config_error.hpp"
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/can_docs.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/value_text.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <map>
#include <thread>
#include <algorithm>

namespace {

using namespace tdh;
using drivers::can::CanLink;
using drivers::can::IoStatus;
using Clock = std::chrono::steady_clock;

struct CanOptions {
  std::string map_file;  // empty: the search order of regs::find_map
  bool verbose = false;
  std::string iface = "can0";
  bool json = false;
  // watch
  int count = 0;
  double duration_s = 0.0;
  double interval_s = 1.0;
  // send
  std::string frame;
  std::vector<std::string> assignments;
  bool dry_run = false;
  bool force = false;
  double timeout_s = 1.0;  // listening for the box's map_version
  // docs
  std::string out = "docs";
};

std::shared_ptr<const plc::CanMap> load_or_report(const CanOptions& o) {
  auto registers = regs::load_map(o.map_file, o.verbose, "tdh-regs can");
  if (!registers) return nullptr;
  try {
    return plc::load_can_map(registers->source(), registers);
  } catch (const config::ConfigError& e) {
    std::cerr << "tdh-regs can: " << e.what() << "\n";
    return nullptr;
  }
}

std::string hex_payload(const plc::CanPayload& p) {
  std::string s;
  char b[4];
  for (unsigned i = 0; i < p.dlc; ++i) {
    std::snprintf(b, sizeof(b), "%02X", p.data[i]);
    s += b;
  }
  return s;
}

std::string id_text(std::uint32_t id, bool extended) {
  char b[16];
  std::snprintf(b, sizeof(b), extended ? "%08X" : "%03X", id);
  return b;
}

// Decimals of a signal: those of its scale and of its offset.
int signal_decimals(const plc::CanSignal& s) {
  return std::max(plc::resolution_decimals(s.scale), s.offset == 0.0 ? 0 : plc::resolution_decimals(s.offset));
}

// Value as a commissioning engineer reads it: the number at the signal's
// resolution (tdh/plc/value_text.hpp, as on Modbus), enum name, bit field
// code with the names of the set bits (`compact`: the fixed-width flag
// string instead, for the table).
std::string signal_text(const plc::CanSignal& s, const plc::DecodedSignal& d, bool compact = false) {
  const plc::Entry& e = *s.register_entry;
  if (!d.valid()) return "INVALID(" + std::string(plc::to_string(d.status)) + ", raw " + std::to_string(d.raw) + ")";
  if (e.type == plc::ValueType::enumeration) {
    const plc::EnumValue* v = e.enum_by_value(static_cast<std::uint16_t>(d.raw));
    return v ? v->name : std::to_string(d.raw);
  }
  if (e.type == plc::ValueType::bits) {
    const auto code = static_cast<std::uint32_t>(d.raw);
    if (compact) return plc::flag_string(e, code);
    char b[16];
    std::snprintf(b, sizeof(b), "0x%04llX", static_cast<unsigned long long>(d.raw));
    std::string t = b;
    for (const plc::BitDef& bit : e.bits) {
      if ((d.raw >> bit.bit) & 1u) t += " " + bit.name;
    }
    return t;
  }
  return plc::format_fixed(d.value, signal_decimals(s));
}

nlohmann::json signal_json(const plc::CanSignal& s, const plc::DecodedSignal& d) {
  nlohmann::json j{{"raw", d.raw}, {"valid", d.valid()}, {"unit", s.unit}, {"text", signal_text(s, d)}};
  const int decimals = signal_decimals(s);
  const plc::ValueType t = s.register_entry->type;
  if (!d.valid()) {
    j["value"] = nullptr;
  } else if (decimals == 0 || t == plc::ValueType::bits || t == plc::ValueType::enumeration) {
    j["value"] = static_cast<std::int64_t>(std::llround(d.value));
  } else {
    j["value"] = plc::round_to_decimals(d.value, decimals);
  }
  if (!d.valid()) j["status"] = std::string(plc::to_string(d.status));
  return j;
}

// Parses VALUE for a signal: a number in SI units or an enum name.
std::optional<double> parse_value(const plc::CanSignal& s, const std::string& text) {
  const plc::Entry& e = *s.register_entry;
  if (const plc::EnumValue* v = e.enum_by_name(text)) return static_cast<double>(v->value) * e.scale;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0') return std::nullopt;
  return v;
}

volatile std::sig_atomic_t g_stop = 0;

struct Seen {
  const plc::CanFrameDef* def = nullptr;
  std::uint32_t id = 0;
  bool extended = false;
  plc::CanPayload payload;
  std::deque<double> times_s;  // kernel receive times within the rate window
  std::uint64_t count = 0;
};

constexpr double kRateWindowS = 2.0;

double rate_hz(const Seen& s) {
  if (s.times_s.size() < 2) return 0.0;
  const double span = s.times_s.back() - s.times_s.front();
  return span > 0 ? static_cast<double>(s.times_s.size() - 1) / span : 0.0;
}

void print_table(const std::map<std::pair<bool, std::uint32_t>, Seen>& seen, double now_s) {
  std::string legends;
  std::printf("%-22s %-8s %-20s %16s %-5s %8s %8s\n", "frame", "id", "signal", "value", "unit", "age_ms", "rate_hz");
  for (const auto& [key, s] : seen) {
    const double age_ms = (now_s - s.times_s.back()) * 1000.0;
    if (s.def == nullptr) {
      std::printf("%-22s %-8s %-20s %16s %-5s %8.0f %8.2f\n", "(not in map)", id_text(s.id, s.extended).c_str(),
                  "-", hex_payload(s.payload).c_str(), "", age_ms, rate_hz(s));
      continue;
    }
    const plc::DecodedFrame d = plc::decode_frame(*s.def, s.payload);
    for (std::size_t i = 0; i < s.def->signals.size(); ++i) {
      const plc::CanSignal& sig = s.def->signals[i];
      const std::string v = d.dlc_ok ? signal_text(sig, d.signals[i], true) : "SHORT FRAME";
      if (sig.register_entry->type == plc::ValueType::bits) legends += plc::flag_legend(*sig.register_entry, 100);
      std::printf("%-22s %-8s %-20s %16s %-5s %8.0f %8.2f\n", i == 0 ? s.def->name.c_str() : "",
                  i == 0 ? id_text(s.id, s.extended).c_str() : "", sig.name.c_str(), v.c_str(), sig.unit.c_str(),
                  age_ms, rate_hz(s));
    }
  }
  std::printf("%s\n", legends.c_str());
  std::fflush(stdout);
}

int run_watch(const CanOptions& o) {
  auto map = load_or_report(o);
  if (!map) return app::kExitUsage;
  drivers::can::SocketCanOptions so;
  so.iface = o.iface;
  CanLink link(so);
  if (!link.ensure_open(Clock::now())) {
    std::cerr << "tdh-regs can watch: " << link.last_error() << "\n";
    return app::kExitCommError;
  }
  std::signal(SIGINT, [](int) { g_stop = 1; });
  std::signal(SIGTERM, [](int) { g_stop = 1; });
  std::map<std::pair<bool, std::uint32_t>, Seen> seen;
  const auto t0 = Clock::now();
  auto next_print = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.interval_s));
  int frames = 0;
  std::string last_link_error;
  bool version_warned = false;
  while (!g_stop) {
    const auto now = Clock::now();
    if (o.duration_s > 0 && now - t0 >= std::chrono::duration<double>(o.duration_s)) break;
    if (o.count > 0 && frames >= o.count) break;
    if (!link.wait_readable(std::chrono::milliseconds{50}) && !link.is_open()) {
      std::this_thread::sleep_for(std::chrono::milliseconds{50});
    }
    drivers::can::Received r;
    while (link.receive(r, Clock::now()) == IoStatus::ok && !(o.count > 0 && frames >= o.count)) {
      const double t_s = std::chrono::duration<double>(r.kernel_time_ns).count();
      if (r.is_error) {
        if (o.json) {
          nlohmann::json j{{"t", t_s}, {"error_frame", true}, {"error_class", r.error.error_class},
                           {"bus_state", drivers::can::to_string(link.bus_state())}};
          std::cout << j.dump() << "\n" << std::flush;
        }
        continue;
      }
      Seen& s = seen[{r.frame.extended, r.frame.id}];
      s.def = map->find_id(r.frame.id, r.frame.extended);
      s.id = r.frame.id;
      s.extended = r.frame.extended;
      s.payload.dlc = r.frame.dlc;
      s.payload.data = r.frame.data;
      s.times_s.push_back(t_s);
      while (s.times_s.size() > 2 && s.times_s.back() - s.times_s.front() > kRateWindowS) s.times_s.pop_front();
      ++s.count;
      ++frames;
      if (s.def && !version_warned) {
        // The box's map_version rides in its heartbeat frame: say once when
        // it differs from the local map, as the Modbus commands do.
        const plc::DecodedFrame d = plc::decode_frame(*s.def, s.payload);
        for (std::size_t i = 0; i < d.count; ++i) {
          if (s.def->signals[i].name != plc::names::map_version || !d.signals[i].valid()) continue;
          version_warned = true;
          if (d.signals[i].raw != map->registers().version()) {
            std::cerr << "tdh-regs can watch: warning: the box on " << o.iface << " serves register map version "
                      << d.signals[i].raw << ", but the local map " << map->registers().source() << " is version "
                      << map->registers().version() << ": signals may be decoded wrongly. Use the box's own map.\n";
          }
        }
      }
      if (o.json) {
        nlohmann::json j{{"t", t_s}, {"id", id_text(s.id, s.extended)}, {"dlc", s.payload.dlc},
                         {"data", hex_payload(s.payload)}, {"rate_hz", rate_hz(s)}};
        if (s.def) {
          j["frame"] = s.def->name;
          const plc::DecodedFrame d = plc::decode_frame(*s.def, s.payload);
          nlohmann::json sig = nlohmann::json::object();
          for (std::size_t i = 0; i < d.count; ++i) sig[s.def->signals[i].name] = signal_json(s.def->signals[i], d.signals[i]);
          j["signals"] = sig;
          if (!d.dlc_ok) j["short_frame"] = true;
        } else {
          j["frame"] = nullptr;
        }
        std::cout << j.dump() << "\n" << std::flush;
      }
    }
    if (link.last_error() != last_link_error) {
      last_link_error = link.last_error();
      if (!last_link_error.empty()) std::cerr << "tdh-regs can watch: " << last_link_error << " (retrying)\n";
    }
    if (!o.json && Clock::now() >= next_print) {
      const double now_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
      print_table(seen, now_s);
      next_print += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.interval_s));
    }
  }
  if (!o.json) {
    const double now_s = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    print_table(seen, now_s);
  }
  return app::kExitOk;
}

// The box's map_version, read from the frame that carries it (the box's
// heartbeat, every 100 ms): listens up to timeout_s for one. Not checked
// (match) when the local CAN map carries no map_version signal.
regs::MapVersionCheck listen_map_version(CanLink& link, const plc::CanMap& map, double timeout_s) {
  regs::MapVersionCheck v;
  v.local = map.registers().version();
  const plc::CanFrameDef* carrier = nullptr;
  std::size_t index = 0;
  for (const plc::CanFrameDef& f : map.frames()) {
    for (std::size_t i = 0; i < f.signals.size() && carrier == nullptr; ++i) {
      if (f.signals[i].name == plc::names::map_version) {
        carrier = &f;
        index = i;
      }
    }
    if (carrier != nullptr) break;
  }
  if (carrier == nullptr) return v;
  v.checked = true;
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(timeout_s));
  while (Clock::now() < end) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now());
    link.wait_readable(std::max(std::chrono::milliseconds{1}, std::min(left, std::chrono::milliseconds{50})));
    drivers::can::Received r;
    while (link.receive(r, Clock::now()) == IoStatus::ok) {
      if (r.is_error || r.frame.id != carrier->id || r.frame.extended != carrier->extended) continue;
      plc::CanPayload p;
      p.dlc = r.frame.dlc;
      p.data = r.frame.data;
      const plc::DecodedFrame d = plc::decode_frame(*carrier, p);
      v.read_ok = true;
      v.valid = d.dlc_ok && index < d.count && d.signals[index].valid();
      v.box = v.valid ? static_cast<std::uint16_t>(d.signals[index].raw) : 0;
      return v;
    }
  }
  v.error = "no " + carrier->name + " frame (" + plc::format_can_id(carrier->id) + ") heard in " +
            plc::format_fixed(timeout_s, 1) + " s: is the box on this bus and running?";
  return v;
}

int run_send(const CanOptions& o) {
  auto map = load_or_report(o);
  if (!map) return app::kExitUsage;
  const plc::CanFrameDef* f = map->find(o.frame);
  if (f == nullptr) {
    std::cerr << "tdh-regs can send: no frame '" << o.frame << "' in the CAN map (see tdh-regs can frames)\n";
    return app::kExitUsage;
  }
  plc::CanPayload p;
  p.dlc = f->dlc;
  std::vector<bool> given(f->signals.size(), false);
  for (const plc::CanSignal& s : f->signals) {
    if (s.invalid_raw) plc::insert_raw(s, *s.invalid_raw, p.data);
  }
  for (const std::string& a : o.assignments) {
    const auto eq = a.find('=');
    if (eq == std::string::npos) {
      std::cerr << "tdh-regs can send: expected SIGNAL=VALUE, got '" << a << "'\n";
      return app::kExitUsage;
    }
    const std::string name = a.substr(0, eq);
    const auto it = std::find_if(f->signals.begin(), f->signals.end(), [&](const plc::CanSignal& s) { return s.name == name; });
    if (it == f->signals.end()) {
      std::cerr << "tdh-regs can send: frame '" << f->name << "' has no signal '" << name << "'\n";
      return app::kExitUsage;
    }
    const std::optional<double> v = parse_value(*it, a.substr(eq + 1));
    if (!v) {
      std::cerr << "tdh-regs can send: '" << a.substr(eq + 1) << "' is not a number or enum name for " << name << "\n";
      return app::kExitUsage;
    }
    const plc::EncodedSignal e = plc::encode_signal(*it, *v);
    if (!e.valid()) {
      std::cerr << "tdh-regs can send: " << name << "=" << *v << " cannot be encoded (" << plc::to_string(e.status)
                << "; range " << it->min << " .. " << it->max << " " << it->unit << ")\n";
      return app::kExitUsage;
    }
    plc::insert_raw(*it, e.raw, p.data);
    given[static_cast<std::size_t>(it - f->signals.begin())] = true;
  }
  for (std::size_t i = 0; i < f->signals.size(); ++i) {
    if (!given[i] && !o.json) {
      std::cerr << "tdh-regs can send: note: " << f->signals[i].name << " not given, sent as "
                << (f->signals[i].invalid_raw ? "its invalid code" : "0") << "\n";
    }
  }
  const std::string line = o.iface + " " + id_text(f->id, f->extended) + "#" + hex_payload(p);
  if (!o.dry_run) {
    drivers::can::SocketCanOptions so;
    so.iface = o.iface;
    so.receive_error_frames = false;
    CanLink link(so);
    if (!link.ensure_open(Clock::now())) {
      std::cerr << "tdh-regs can send: " << link.last_error() << "\n";
      return app::kExitCommError;
    }
    const regs::MapVersionCheck version = listen_map_version(link, *map, o.timeout_s);
    if (!version.match()) {
      std::cerr << "tdh-regs can send: " << version.warning("the box on " + o.iface, map->registers().source())
                << "\n";
      if (!o.force) {
        std::cerr << "tdh-regs can send: " << f->name << " not sent: "
                  << (version.read_ok && version.valid ? "the register maps differ"
                                                       : "the box's map_version could not be compared with the local map")
                  << " (see the warning)\n";
        return app::kExitUsage;
      }
      std::cerr << "tdh-regs can send: --force: sending " << f->name << " although the register maps may differ\n";
    }
    drivers::can::CanFrame cf;
    cf.id = f->id;
    cf.extended = f->extended;
    cf.dlc = p.dlc;
    cf.data = p.data;
    const IoStatus st = link.send(cf, Clock::now());
    if (st != IoStatus::ok) {
      std::cerr << "tdh-regs can send: " << drivers::can::to_string(st) << ": " << link.last_error() << "\n";
      return app::kExitCommError;
    }
  }
  const plc::DecodedFrame d = plc::decode_frame(*f, p);
  if (o.json) {
    nlohmann::json sig = nlohmann::json::object();
    for (std::size_t i = 0; i < d.count; ++i) sig[f->signals[i].name] = signal_json(f->signals[i], d.signals[i]);
    nlohmann::json j{{"frame", f->name}, {"id", id_text(f->id, f->extended)}, {"dlc", p.dlc},
                     {"data", hex_payload(p)}, {"sent", !o.dry_run}, {"signals", sig}};
    std::cout << j.dump() << "\n";
  } else {
    std::cout << line << "\n";
    for (std::size_t i = 0; i < d.count; ++i) {
      std::cout << "  " << f->signals[i].name << " = " << signal_text(f->signals[i], d.signals[i]) << " "
                << f->signals[i].unit << "\n";
    }
  }
  return app::kExitOk;
}

int run_frames(const CanOptions& o) {
  auto map = load_or_report(o);
  if (!map) return app::kExitUsage;
  if (o.json) {
    nlohmann::json out = nlohmann::json::array();
    for (const plc::CanFrameDef& f : map->frames()) {
      nlohmann::json sigs = nlohmann::json::array();
      for (const plc::CanSignal& s : f.signals) {
        sigs.push_back({{"name", s.name}, {"start_bit", s.start_bit}, {"length", s.length},
                        {"byte_order", std::string(plc::to_string(s.byte_order))}, {"signed", s.is_signed},
                        {"scale", s.scale}, {"offset", s.offset}, {"unit", s.unit}, {"min", s.min}, {"max", s.max}});
      }
      out.push_back({{"name", f.name}, {"id", plc::format_can_id(f.id)}, {"extended", f.extended}, {"dlc", f.dlc},
                     {"direction", std::string(plc::to_string(f.direction))}, {"period_s", f.period_s},
                     {"signals", sigs}});
    }
    std::cout << out.dump(2) << "\n";
    return app::kExitOk;
  }
  std::cout << plc::generate_can_markdown(*map);
  return app::kExitOk;
}

int run_docs(const CanOptions& o) {
  auto map = load_or_report(o);
  if (!map) return app::kExitUsage;
  std::filesystem::create_directories(o.out);
  const auto dbc = (std::filesystem::path(o.out) / "register_map.dbc").string();
  const auto md = (std::filesystem::path(o.out) / "register_map_can.md").string();
  config::write_file_atomic(dbc, plc::generate_dbc(*map));
  config::write_file_atomic(md, plc::generate_can_markdown(*map));
  std::cout << "wrote " << dbc << " and " << md << "\n";
  return app::kExitOk;
}

const app::Subcommand reg{
    "can", "CAN side of the map: watch and decode frames live, send one, list frames, generate the DBC",
    [](CLI::App& sub) {
      auto o = std::make_shared<CanOptions>();
      sub.require_subcommand(1);
      sub.add_option("--map", o->map_file,
                     "Register map file with the can section (default: $TDH_REGISTER_MAP, ./config/register_map.yaml, "
                     "/etc/tdh-vision/register_map.yaml, the first that exists)");
      sub.add_flag("--verbose,-v", o->verbose, "Say which register map file is used");
      CLI::App* watch = sub.add_subcommand("watch", "Decode frames live by the map (value, unit, age, rate)");
      watch->add_option("--iface", o->iface, "SocketCAN interface")->capture_default_str();
      watch->add_flag("--json", o->json, "One JSON object per frame");
      watch->add_option("--count", o->count, "Stop after N frames (0: until interrupted)");
      watch->add_option("--duration", o->duration_s, "Stop after S seconds (0: until interrupted)");
      watch->add_option("--interval", o->interval_s, "Seconds between tables (text mode)")->capture_default_str();
      CLI::App* send = sub.add_subcommand("send", "Encode one frame by the map and send it");
      send->add_option("frame", o->frame, "Frame name (see tdh-regs can frames)")->required();
      send->add_option("signals", o->assignments, "SIGNAL=VALUE (SI units or enum names)");
      send->add_option("--iface", o->iface, "SocketCAN interface")->capture_default_str();
      send->add_flag("--json", o->json, "Print the frame as JSON");
      send->add_flag("--dry-run", o->dry_run, "Only encode and print (no bus, no map_version check)");
      send->add_flag("--force", o->force, "Send although the box's map_version differs from the local map's");
      send->add_option("--timeout", o->timeout_s, "Seconds to listen for the box's heartbeat frame (its map_version)")
          ->check(CLI::Range(0.1, 60.0))
          ->capture_default_str();
      CLI::App* frames = sub.add_subcommand("frames", "List the frames and signals of the map");
      frames->add_flag("--json", o->json, "As JSON");
      CLI::App* docs = sub.add_subcommand("docs", "Write register_map.dbc and register_map_can.md");
      docs->add_option("--out", o->out, "Output directory")->capture_default_str();
      // --map may also follow the subcommand: tdh-regs can send ... --map FILE.
      for (CLI::App* c : {watch, send, frames, docs}) c->fallthrough();
      return [o, watch, send, frames, docs] {
        if (watch->parsed()) return run_watch(*o);
        if (send->parsed()) return run_send(*o);
        if (frames->parsed()) return run_frames(*o);
        if (docs->parsed()) return run_docs(*o);
        return app::kExitUsage;
      };
    }};

}  // namespace
