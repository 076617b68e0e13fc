// `tdh-regs check`: the commissioning checklist against a live box. Reads
// both blocks every 50 ms for --duration seconds (one FC04 and one FC03 per
// read, so every figure comes from what the box serves) and prints one line
// per item, ok / warn / fail with its figure:
//   reachable        answers, round trip (median and max of every request)
//   map version      the box's map_version against the local map's
//   plc heartbeat    plc_heartbeat (as the box received it) changing, and how often
//   vision heartbeat vision_heartbeat changing, and how often
//   cameras          camera_left_ok and camera_right_ok
//   calibrated       an active model, with its accuracy test figures
//   results          results_valid, their age (data_age) and rate (result_counter)
//   encoder          encoder_counter (as the box received it) advancing: the sample rate
//   epipolar health  model_degraded clear (the epipolar residual monitor of the active model)
// Exit 0 when no item fails (warnings pass), 1 when one fails or the box does
// not answer, 2 on bad usage. --json prints the items as one JSON object.
#include "regs_common.hpp"
#include "subcommand.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/value_text.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <thread>
#include <utility>

namespace {

using namespace tdh;
namespace n = plc::names;
using Clock = std::chrono::steady_clock;

struct CheckOptions {
  regs::LinkOptions link;
  double duration_s = 2.0;
  double period_s = 0.05;
};

enum class Verdict { ok, warn, fail };
const char* to_text(Verdict v) { return v == Verdict::ok ? "ok" : v == Verdict::warn ? "warn" : "fail"; }

struct Item {
  explicit Item(std::string n) : name(std::move(n)) {}
  Item(std::string n, Verdict v, std::string t) : name(std::move(n)), verdict(v), text(std::move(t)) {}
  std::string name;
  Verdict verdict = Verdict::ok;
  std::string text;
  nlohmann::json figures = nlohmann::json::object();
};

// One read of both blocks.
struct Sample {
  double t_s = 0.0;
  bool ok = false;
  std::vector<std::uint16_t> input, holding;
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

class Box {
 public:
  Box(const plc::RegisterMap& map, const std::vector<Sample>& samples) : map_(map), samples_(samples) {
    for (const Sample& s : samples_) {
      if (s.ok) good_.push_back(&s);
    }
  }
  bool any() const { return !good_.empty(); }
  const plc::Entry* entry(std::string_view name) const { return map_.find(name); }
  plc::Decoded at(const Sample& s, std::string_view name) const {
    const plc::Entry* e = map_.find(name);
    if (!e) return {std::nan(""), 0, plc::CodecStatus::wrong_size};
    const auto& w = e->block == plc::Block::input ? s.input : s.holding;
    if (w.size() < static_cast<std::size_t>(e->address + e->word_count())) {
      return {std::nan(""), 0, plc::CodecStatus::wrong_size};
    }
    return regs::decode_in(*e, w);
  }
  plc::Decoded last(std::string_view name) const { return at(*good_.back(), name); }
  bool bit(const Sample& s, std::string_view bit_name) const {
    const plc::Entry* st = map_.find(n::status);
    const auto i = st ? st->bit_index(bit_name) : std::nullopt;
    return i && ((at(s, n::status).code >> *i) & 1u);
  }
  // Reads in which a status bit was set.
  std::size_t bit_count(std::string_view bit_name) const {
    return static_cast<std::size_t>(std::count_if(good_.begin(), good_.end(), [&](const Sample* s) { return bit(*s, bit_name); }));
  }
  bool last_bit(std::string_view bit_name) const { return bit(*good_.back(), bit_name); }

  // A wrapping counter over the window: how far it advanced (steps between
  // consecutive reads, modulo its wrap), how many reads saw a change, and
  // when it last changed.
  struct Counter {
    bool present = false;
    double steps = 0.0;
    std::size_t changes = 0;
    double span_s = 0.0;
    double since_change_s = 0.0;
    std::uint32_t last = 0;
    double largest_step = 0.0;
    // A counter that goes backwards or jumps (a PLC toggling its heartbeat
    // 0/1 is within the contract) is judged by the changes seen instead.
    bool counts() const { return largest_step <= 1000.0; }
    double rate() const {
      if (span_s <= 0) return 0.0;
      return (counts() ? steps : static_cast<double>(changes)) / span_s;
    }
  };
  Counter counter(std::string_view name) const {
    Counter c;
    const plc::Entry* e = map_.find(name);
    if (!e || good_.empty()) return c;
    c.present = true;
    const double modulo = e->is_32bit() ? 4294967296.0 : 65536.0;
    double changed_t = good_.front()->t_s;
    for (std::size_t i = 1; i < good_.size(); ++i) {
      const std::uint32_t a = at(*good_[i - 1], name).code;
      const std::uint32_t b = at(*good_[i], name).code;
      if (a != b) {
        const double step = std::fmod(static_cast<double>(b) - static_cast<double>(a) + modulo, modulo);
        c.steps += step;
        c.largest_step = std::max(c.largest_step, step);
        ++c.changes;
        changed_t = good_[i]->t_s;
      }
    }
    c.span_s = good_.back()->t_s - good_.front()->t_s;
    c.since_change_s = good_.back()->t_s - changed_t;
    c.last = at(*good_.back(), name).code;
    return c;
  }
  std::size_t reads() const { return good_.size(); }
  std::string fault_text() const {
    const plc::Entry* e = map_.find(n::fault_code);
    return e ? plc::value_text(*e, last(n::fault_code)) : "?";
  }

 private:
  const plc::RegisterMap& map_;
  const std::vector<Sample>& samples_;
  std::vector<const Sample*> good_;
};

Item heartbeat_item(const Box& box, const std::string& label, std::string_view name, double min_rate_hz,
                    const std::string& unit_text, const std::string& why_low) {
  Item it{label};
  const Box::Counter c = box.counter(name);
  if (!c.present) {
    it.verdict = Verdict::warn;
    it.text = "the map has no " + std::string(name);
    return it;
  }
  it.figures = {{"rate_hz", c.rate()}, {"steps", c.steps}, {"changes", c.changes}, {"window_s", c.span_s},
                {"last", c.last}};
  if (c.changes == 0) {
    it.verdict = Verdict::fail;
    it.text = "not changing: " + std::string(name) + " stuck at " + std::to_string(c.last) + " for " +
              fmt("%.1f s", c.span_s);
    return it;
  }
  it.text = c.counts() ? fmt("changing, %.1f ", c.rate()) + unit_text + " (" + std::string(name) + " +" +
                             fmt("%.0f", c.steps) + " in " + fmt("%.1f s", c.span_s) + ")"
                       : fmt("changing, %.1f changes/s seen", c.rate()) + " (" + std::string(name) + " is no counter: " +
                             std::to_string(c.changes) + " changes in " + std::to_string(box.reads()) + " reads)";
  if (c.since_change_s > std::max(1.0, 0.5 * c.span_s)) {
    it.verdict = Verdict::fail;
    it.text = "stopped: " + std::string(name) + " last changed " + fmt("%.1f s", c.since_change_s) +
              " before the end of the window (stuck at " + std::to_string(c.last) + ")";
  } else if (c.rate() < min_rate_hz) {
    it.verdict = Verdict::warn;
    it.text += "; " + why_low;
  }
  return it;
}

std::vector<Item> judge(const plc::RegisterMap& map, const regs::MapVersionCheck& version,
                        const std::vector<Sample>& samples, const std::vector<double>& rtt_s,
                        const std::string& peer) {
  std::vector<Item> items;
  const Box box(map, samples);
  const std::size_t failed_reads =
      static_cast<std::size_t>(std::count_if(samples.begin(), samples.end(), [](const Sample& s) { return !s.ok; }));
  {
    Item it{"reachable"};
    std::vector<double> r = rtt_s;
    std::sort(r.begin(), r.end());
    const double median = r.empty() ? 0.0 : r[r.size() / 2];
    const double worst = r.empty() ? 0.0 : r.back();
    it.figures = {{"rtt_median_ms", median * 1e3}, {"rtt_max_ms", worst * 1e3}, {"requests", r.size()},
                  {"failed_reads", failed_reads}};
    it.text = peer + " answers, round trip " + fmt("%.2f ms", median * 1e3) + " median, " +
              fmt("%.2f ms", worst * 1e3) + " max over " + std::to_string(r.size()) + " requests";
    if (!box.any()) {
      it.verdict = Verdict::fail;
      it.text = peer + " accepts the connection but no read of the blocks succeeded";
    } else if (failed_reads > 0) {
      it.verdict = Verdict::warn;
      it.text += "; " + std::to_string(failed_reads) + " of " + std::to_string(samples.size()) + " reads failed";
    } else if (median > 0.02) {
      // The PLC polls every scan (10 ms recommended): the link must answer well inside one.
      it.verdict = Verdict::warn;
      it.text += "; slow for a 10 ms PLC scan";
    } else if (!box.last_bit(n::bit_online)) {
      it.verdict = Verdict::warn;
      it.text += "; but the online bit is clear";
    }
    items.push_back(it);
    if (!box.any()) return items;
  }
  {
    Item it{"map version"};
    it.figures = {{"local", version.local}, {"box", version.read_ok && version.valid ? nlohmann::json(version.box) : nlohmann::json(nullptr)}};
    if (!version.checked) {
      it.verdict = Verdict::warn;
      it.text = "the local map has no map_version entry to compare";
    } else if (!version.read_ok) {
      it.verdict = Verdict::fail;
      it.text = "could not read map_version (" + version.error + "); local map is version " +
                std::to_string(version.local);
    } else if (!version.valid) {
      it.verdict = Verdict::fail;
      it.text = "the box publishes no valid map_version; local map is version " + std::to_string(version.local);
    } else if (version.box != version.local) {
      it.verdict = Verdict::fail;
      it.text = "box serves version " + std::to_string(version.box) + ", local map " + map.source() + " is version " +
                std::to_string(version.local) + ": use the box's map";
    } else {
      it.text = "box and local map " + map.source() + " are both version " + std::to_string(version.local);
    }
    items.push_back(it);
  }
  {
    Item it = heartbeat_item(box, "plc heartbeat", n::plc_heartbeat, 10.0, "steps/s",
                             "the contract asks for a change every PLC scan, at least 10 Hz");
    const bool link_ok = box.last_bit(n::bit_plc_link_ok);
    it.figures["plc_link_ok"] = link_ok;
    if (it.verdict != Verdict::fail && !link_ok) {
      it.verdict = Verdict::warn;
      it.text += "; but plc_link_ok is clear";
    } else if (it.verdict == Verdict::fail) {
      it.text += std::string("; plc_link_ok ") + (link_ok ? "set" : "clear") + ", fault " + box.fault_text();
    }
    items.push_back(it);
  }
  items.push_back(heartbeat_item(box, "vision heartbeat", n::vision_heartbeat, 5.0, "steps/s",
                                 "slower than the contract's 10 Hz"));
  {
    Item it{"cameras"};
    const std::size_t reads = box.reads();
    const std::size_t l = box.bit_count(n::bit_camera_left_ok), r = box.bit_count(n::bit_camera_right_ok);
    const bool l_now = box.last_bit(n::bit_camera_left_ok), r_now = box.last_bit(n::bit_camera_right_ok);
    it.figures = {{"left_ok_reads", l}, {"right_ok_reads", r}, {"reads", reads}};
    if (!l_now || !r_now) {
      it.verdict = Verdict::fail;
      it.text = std::string(!l_now && !r_now ? "both cameras lost" : !l_now ? "left camera lost" : "right camera lost") +
                " (camera_left_ok " + (l_now ? "set" : "clear") + ", camera_right_ok " + (r_now ? "set" : "clear") +
                "), fault " + box.fault_text();
    } else if (l < reads || r < reads) {
      it.verdict = Verdict::warn;
      it.text = "both ok now, but left ok in " + std::to_string(l) + " and right ok in " + std::to_string(r) + " of " +
                std::to_string(reads) + " reads";
    } else {
      it.text = "left and right ok in all " + std::to_string(reads) + " reads";
    }
    items.push_back(it);
  }
  {
    Item it{"calibrated"};
    const bool cal = box.last_bit(n::bit_calibrated);
    const plc::Decoded pts = box.last(n::accuracy_points), mae = box.last(n::accuracy_mae),
                       mx = box.last(n::accuracy_max), rms = box.last(n::accuracy_rms);
    it.figures["calibrated"] = cal;
    if (!cal) {
      it.verdict = Verdict::fail;
      it.text = "no active model: run the in-situ calibration (docs/operations.md)";
      if (box.last_bit(n::bit_calibrating)) it.text += "; a calibration is running";
    } else if (!pts.valid() || pts.value <= 0 || !mae.valid() || !mx.valid() || !rms.valid()) {
      it.verdict = Verdict::warn;
      it.text = "an active model, but no accuracy test figures (a model installed without the in-situ test)";
    } else {
      it.figures.update({{"accuracy_points", pts.value}, {"accuracy_mae_mm", mae.value * 1e3},
                         {"accuracy_max_mm", mx.value * 1e3}, {"accuracy_rms_mm", rms.value * 1e3}});
      it.text = "active model; accuracy test on " + fmt("%.0f", pts.value) + " held-out points: mean " +
                plc::format_fixed(mae.value * 1e3, 2) + " mm, max " + plc::format_fixed(mx.value * 1e3, 2) +
                " mm, rms " + plc::format_fixed(rms.value * 1e3, 2) + " mm";
    }
    items.push_back(it);
  }
  {
    Item it{"results"};
    const std::size_t reads = box.reads(), valid = box.bit_count(n::bit_results_valid);
    const Box::Counter rc = box.counter(n::result_counter);
    const plc::Decoded age = box.last(n::data_age);
    it.figures = {{"valid_reads", valid}, {"reads", reads}, {"results_per_s", rc.rate()},
                  {"data_age_ms", age.valid() ? nlohmann::json(age.value * 1e3) : nlohmann::json(nullptr)}};
    const std::string age_text = age.valid() ? ", age " + plc::format_fixed(age.value * 1e3, 0) + " ms" : "";
    const std::string rate_text = fmt(", %.1f results/s", rc.rate());
    if (valid == 0) {
      it.verdict = Verdict::fail;
      it.text = "results_valid never set in " + std::to_string(reads) + " reads; fault " + box.fault_text() +
                (box.last_bit(n::bit_target_in_reach) ? "" : ", target_in_reach clear");
    } else if (rc.changes == 0) {
      it.verdict = Verdict::fail;
      it.text = "results_valid set but result_counter not changing (stuck at " + std::to_string(rc.last) + ")";
    } else if (valid < reads) {
      it.verdict = Verdict::warn;
      it.text = "valid in " + std::to_string(valid) + " of " + std::to_string(reads) + " reads" + age_text + rate_text +
                "; fault " + box.fault_text();
    } else {
      it.text = "valid in all " + std::to_string(reads) + " reads" + age_text + rate_text;
    }
    items.push_back(it);
  }
  {
    Item it = heartbeat_item(box, "encoder", n::encoder_counter, 50.0, "samples/s",
                             "the contract recommends one sample per 10 ms scan");
    if (it.verdict == Verdict::fail) it.text += "; fault " + box.fault_text();
    items.push_back(it);
  }
  {
    Item it{"epipolar health"};
    const std::size_t degraded = box.bit_count(n::bit_model_degraded);
    it.figures = {{"degraded_reads", degraded}, {"reads", box.reads()}};
    if (!box.last_bit(n::bit_calibrated)) {
      it.verdict = Verdict::warn;
      it.text = "no active model to judge";
    } else if (box.last_bit(n::bit_model_degraded)) {
      it.verdict = Verdict::fail;
      it.text = "model_degraded set: the images no longer agree with the model's epipolar geometry (a camera moved?); "
                "recalibrate";
    } else if (degraded > 0) {
      it.verdict = Verdict::warn;
      it.text = "model_degraded clear now, set in " + std::to_string(degraded) + " of " + std::to_string(box.reads()) +
                " reads";
    } else {
      it.text = "model_degraded clear: the images agree with the model's epipolar geometry";
    }
    items.push_back(it);
  }
  return items;
}

int run_check(const CheckOptions& o) {
  auto map = regs::load_map_or_report(o.link);
  if (!map) return app::kExitUsage;
  const std::string peer = regs::peer_text(o.link);
  auto print = [&](const std::vector<Item>& items) {
    std::size_t counts[3] = {0, 0, 0};
    for (const Item& it : items) ++counts[static_cast<int>(it.verdict)];
    const bool pass = counts[2] == 0;
    if (o.link.json) {
      nlohmann::json j{{"box", peer}, {"map", map->source()}, {"pass", pass}, {"items", nlohmann::json::array()}};
      for (const Item& it : items) {
        j["items"].push_back({{"item", it.name}, {"verdict", to_text(it.verdict)}, {"text", it.text},
                              {"figures", it.figures}});
      }
      std::cout << j.dump(2) << "\n";
    } else {
      for (const Item& it : items) std::printf("%-5s %-17s %s\n", to_text(it.verdict), it.name.c_str(), it.text.c_str());
      std::printf("check: %zu ok, %zu warn, %zu fail: %s\n", counts[0], counts[1], counts[2],
                  pass ? "PASS" : "FAIL");
    }
    std::fflush(stdout);
    return pass ? app::kExitOk : 1;
  };
  if (!o.link.json) {
    std::printf("tdh-regs check  %s  map %s (version %u)  sampling %.1f s\n", peer.c_str(), map->source().c_str(),
                static_cast<unsigned>(map->version()), o.duration_s);
    std::fflush(stdout);
  }
  // Not reaching the box is the first item's failure, not a message of its own.
  std::string error;
  std::optional<regs::Connection> conn = regs::open_connection(o.link, *map, error);
  if (!conn) return print({Item("reachable", Verdict::fail, "no answer: " + error)});
  std::vector<Sample> samples;
  std::vector<double> rtt;
  const auto t0 = Clock::now();
  auto next = t0;
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.period_s));
  const auto end = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.duration_s));
  do {
    Sample s;
    s.t_s = std::chrono::duration<double>(Clock::now() - t0).count();
    auto a = Clock::now();
    auto st = regs::read_block(conn->client, *map, plc::Block::input, s.input);
    rtt.push_back(std::chrono::duration<double>(Clock::now() - a).count());
    if (st.ok()) {
      a = Clock::now();
      st = regs::read_block(conn->client, *map, plc::Block::holding, s.holding);
      rtt.push_back(std::chrono::duration<double>(Clock::now() - a).count());
    }
    s.ok = st.ok();
    samples.push_back(std::move(s));
    if (!st.ok() && st.kind == drivers::modbus::Status::Kind::comm_error) {
      conn->client.close();
      conn->client.connect();
    }
    next += period;
    std::this_thread::sleep_until(next);
  } while (Clock::now() < end);
  return print(judge(*map, conn->version, samples, rtt, peer));
}

const app::Subcommand reg{
    "check", "Commissioning checklist against a live box: one line per item, exit 0 when none fails",
    [](CLI::App& sub) {
      auto o = std::make_shared<CheckOptions>();
      regs::add_link_options(sub, o->link);
      sub.add_option("--duration", o->duration_s, "Seconds to watch the box (heartbeats, rates)")
          ->check(CLI::Range(0.5, 600.0))
          ->capture_default_str();
      return [o] { return run_check(*o); };
    }};

}  // namespace
