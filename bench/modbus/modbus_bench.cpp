// Modbus TCP server figures on loopback (ports 15050-15051), ours against a
// bare libmodbus server measured the same way in the same run:
//  - round trip of a full input-block read (FC04, the whole input block),
//    p50 / p99 / p99.9 / max, with 1 and 4 clients each polling every 10 ms
//    (random phases, like independent PLCs and HMIs) while a publisher swaps
//    results into the register image at 100 Hz (target p99 < 300 us). The
//    same client threads poll both servers, back to back in each period, so
//    a change of the machine's load hits both; thousands of polls per server
//    and configuration, so p99 is not the second-worst sample;
//  - requests/s of one client flat out against each (alternating rounds
//    too), and the ratio of time per request ours / bare (target < 1.3);
//  - the answer path alone, without any wake-up: one FC04 request answered
//    onto a socketpair by our handle_request (read_words + modbus_reply) and
//    by modbus_reply on a modbus_mapping_t, p50 / p99 / max per call, with
//    the 100 Hz publisher and with a publisher swapping flat out (a reader
//    of the image must never wait for it).
// The bare server is libmodbus' own multi-client loop (select over every
// socket, modbus_receive, modbus_reply on a modbus_mapping_t), the loop of
// libmodbus' tests/bandwidth-server-many-up.c: the floor of what any server
// on this machine can answer in, wake-up jitter included.
//
// TDH_BENCH_POLL_SCALE=0.2 shortens the polling phases (quick look); the
// default run takes about 40 s.
#include "tdh/drivers/modbus/client.hpp"
#include "tdh/drivers/modbus/request.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/names.hpp"

#include <benchmark/benchmark.h>
#include <spdlog/spdlog.h>

#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace tdh;
using Clock = std::chrono::steady_clock;

constexpr std::uint16_t kOurPort = 15050;
constexpr std::uint16_t kBarePort = 15051;
constexpr auto kPollPeriod = std::chrono::milliseconds(10);

std::shared_ptr<const plc::RegisterMap> product_map() {
  static auto map = plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return map;
}

double poll_scale() {
  const char* s = std::getenv("TDH_BENCH_POLL_SCALE");
  const double v = s ? std::atof(s) : 1.0;
  return v > 0 ? v : 1.0;
}

std::string load_average() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

// Our server on the product map, and the publisher that swaps a new result
// into its image every 10 ms for the whole run (it loads the machine the
// same way while the bare server is measured).
struct OurServer {
  plc::RegisterImage image{product_map()};
  drivers::modbus::TcpServer server{image, [] {
                                      drivers::modbus::TcpServerConfig c;
                                      c.bind = "127.0.0.1";
                                      c.port = kOurPort;
                                      c.max_clients = 8;
                                      return c;
                                    }()};
  std::atomic<bool> stop{false};
  std::thread publisher;
  OurServer() {
    server.start();
    publisher = std::thread([this] {
      auto next = Clock::now();
      for (int i = 0; !stop; ++i) {
        image.update_input([&](plc::InputUpdate& u) {
          u.set(plc::names::grab_x, 0.001 * (i % 1000));
          u.set(plc::names::grab_y, 1.5 + 0.0001 * (i % 1000));
          u.set(plc::names::result_counter, i % 65536);
        });
        next += kPollPeriod;
        std::this_thread::sleep_until(next);
      }
    });
  }
  ~OurServer() {
    stop = true;
    publisher.join();
    server.stop();
  }
};

OurServer& ours() {
  static OurServer s;
  return s;
}

// libmodbus' own many-clients server loop, the baseline.
struct BareServer {
  std::thread thread;
  std::atomic<bool> stop{false};
  BareServer() {
    modbus_t* ctx = modbus_new_tcp("127.0.0.1", kBarePort);
    const int listen_fd = modbus_tcp_listen(ctx, 8);
    thread = std::thread([this, ctx, listen_fd] {
      modbus_mapping_t* mapping = modbus_mapping_new(0, 0, 0, static_cast<int>(product_map()->input_size()));
      std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
      fd_set clients;
      FD_ZERO(&clients);
      FD_SET(listen_fd, &clients);
      int max_fd = listen_fd;
      while (!stop) {
        fd_set ready = clients;
        timeval tv{0, 100000};  // look at `stop` now and then
        if (::select(max_fd + 1, &ready, nullptr, nullptr, &tv) < 0) break;
        for (int fd = 0; fd <= max_fd; ++fd) {
          if (!FD_ISSET(fd, &ready)) continue;
          if (fd == listen_fd) {
            int listen_copy = listen_fd;
            const int c = modbus_tcp_accept(ctx, &listen_copy);
            if (c >= 0) {
              FD_SET(c, &clients);
              max_fd = std::max(max_fd, c);
            }
            continue;
          }
          modbus_set_socket(ctx, fd);
          const int rc = modbus_receive(ctx, query);
          if (rc > 0) {
            modbus_reply(ctx, query, rc, mapping);
          } else if (rc < 0) {
            ::close(fd);
            FD_CLR(fd, &clients);
          }
        }
      }
      for (int fd = 0; fd <= max_fd; ++fd) {
        if (FD_ISSET(fd, &clients)) ::close(fd);
      }
      modbus_set_socket(ctx, -1);
      modbus_mapping_free(mapping);
      modbus_free(ctx);
    });
  }
  ~BareServer() {
    stop = true;
    thread.join();
  }
};

BareServer& bare() {
  static BareServer s;
  return s;
}

struct Percentiles {
  std::size_t n = 0;
  double p50 = 0, p99 = 0, p999 = 0, max = 0;
  // Share of samples above the 300 us target: when the tail is made of
  // preemptions by other processes, p99 jumps between the floor and the
  // preempted population; this count moves smoothly (binomial error).
  double over_target = 0;
};

Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) { return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)]; };
  p.n = v.size();
  p.p50 = at(0.50);
  p.p99 = at(0.99);
  p.p999 = at(0.999);
  p.max = v.back();
  const auto over = std::upper_bound(v.begin(), v.end(), 300.0);
  p.over_target = static_cast<double>(v.end() - over) / static_cast<double>(v.size());
  return p;
}

// `clients` threads, each with one connection to our server and one to the
// bare one, each reading the whole input block from both every 10 ms (from a
// random phase, the two reads back to back, which one first alternating
// every period) for `duration`. So both servers see the same clients with
// the same polling, and a burst of load from elsewhere on the machine (a
// compile, tens of ms to seconds) hits both servers' samples alike: the
// pairs separate the machine's wake-up jitter from the server's own cost.
// Returns false if a client could not connect or a read failed (a failed
// read is not a latency).
bool poll_both(int clients, Clock::duration duration, std::mt19937& rng, std::vector<double>& out_ours,
               std::vector<double>& out_bare) {
  const std::size_t polls = static_cast<std::size_t>(duration / kPollPeriod) + 2;
  std::vector<std::vector<double>> lat_ours(static_cast<std::size_t>(clients)),
      lat_bare(static_cast<std::size_t>(clients));
  std::atomic<bool> failed{false};
  std::uniform_int_distribution<int> phase_us(0, 9999);
  std::vector<int> phases;
  for (int k = 0; k < clients; ++k) phases.push_back(phase_us(rng));
  const auto start = Clock::now() + std::chrono::milliseconds(50);
  const auto end = start + duration;
  std::vector<std::thread> threads;
  for (int k = 0; k < clients; ++k) {
    threads.emplace_back([&, k] {
      const auto ku = static_cast<std::size_t>(k);
      lat_ours[ku].reserve(polls);
      lat_bare[ku].reserve(polls);
      auto c_ours = drivers::modbus::Client::tcp("127.0.0.1", kOurPort);
      auto c_bare = drivers::modbus::Client::tcp("127.0.0.1", kBarePort);
      c_ours.set_response_timeout(1.0);
      c_bare.set_response_timeout(1.0);
      if (!c_ours.connect().ok() || !c_bare.connect().ok()) {
        failed = true;
        return;
      }
      std::vector<std::uint16_t> w(product_map()->input_size());
      auto timed_read = [&](drivers::modbus::Client& c, std::vector<double>& lat) {
        const auto t0 = Clock::now();
        if (!c.read_input(0, w).ok()) return false;
        lat.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
        return true;
      };
      bool ours_first = k % 2 == 0;
      for (auto next = start + std::chrono::microseconds(phases[ku]); next < end; next += kPollPeriod) {
        std::this_thread::sleep_until(next);
        const bool ok = ours_first ? timed_read(c_ours, lat_ours[ku]) && timed_read(c_bare, lat_bare[ku])
                                   : timed_read(c_bare, lat_bare[ku]) && timed_read(c_ours, lat_ours[ku]);
        if (!ok) {
          failed = true;
          return;
        }
        ours_first = !ours_first;
      }
    });
  }
  for (auto& t : threads) t.join();
  for (auto& l : lat_ours) out_ours.insert(out_ours.end(), l.begin(), l.end());
  for (auto& l : lat_bare) out_bare.insert(out_bare.end(), l.begin(), l.end());
  return !failed;
}

struct PollFigures {
  int clients = 0;
  Percentiles ours, bare;
};
std::vector<PollFigures> g_poll;
double g_ours_rps = 0, g_bare_rps = 0;
std::string g_load_start;

void BM_FullBlockRoundTrip_Poll10ms(benchmark::State& state) {
  ours();
  bare();
  const int clients = static_cast<int>(state.range(0));
  // 1 client: 20 s (2000 polls of each server); 4 clients: 8 s (3200 polls of each).
  const double duration_s = (clients == 1 ? 20.0 : 8.0) * poll_scale();
  std::mt19937 rng(static_cast<unsigned>(clients));
  std::vector<double> lat_ours, lat_bare;
  for (auto _ : state) {
    if (!poll_both(clients, std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(duration_s)),
                   rng, lat_ours, lat_bare)) {
      state.SkipWithError("a poll failed");
      return;
    }
  }
  PollFigures f{clients, percentiles(lat_ours), percentiles(lat_bare)};
  g_poll.push_back(f);
  state.counters["ours_p50_us"] = f.ours.p50;
  state.counters["ours_p99_us"] = f.ours.p99;
  state.counters["bare_p50_us"] = f.bare.p50;
  state.counters["bare_p99_us"] = f.bare.p99;
  state.counters["polls_each"] = static_cast<double>(std::min(f.ours.n, f.bare.n));
}
BENCHMARK(BM_FullBlockRoundTrip_Poll10ms)->Arg(1)->Arg(4)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// One client per server reading flat out, ours and bare alternating in
// 0.25 s rounds (the machine's load drifts on the scale of seconds; one long
// run each made the ratio swing between 0.5 and 1.3).
void BM_FlatOut_OursVsBare(benchmark::State& state) {
  ours();
  bare();
  auto c_ours = drivers::modbus::Client::tcp("127.0.0.1", kOurPort);
  auto c_bare = drivers::modbus::Client::tcp("127.0.0.1", kBarePort);
  if (!c_ours.connect().ok() || !c_bare.connect().ok()) {
    state.SkipWithError("connect failed");
    return;
  }
  std::vector<std::uint16_t> w(product_map()->input_size());
  constexpr int kRounds = 12;
  constexpr auto kRound = std::chrono::milliseconds(250);
  std::int64_t n_ours = 0, n_bare = 0;
  double s_ours = 0, s_bare = 0;
  for (auto _ : state) {
    for (int r = 0; r < 2 * kRounds; ++r) {
      const bool is_ours = (r % 4 == 0 || r % 4 == 3);  // ours, bare, bare, ours, ...
      auto& c = is_ours ? c_ours : c_bare;
      std::int64_t n = 0;
      const auto t0 = Clock::now();
      const auto end = t0 + kRound;
      while (Clock::now() < end) {
        if (!c.read_input(0, w).ok()) {
          state.SkipWithError("a flat-out read failed");
          return;
        }
        ++n;
      }
      const double s = std::chrono::duration<double>(Clock::now() - t0).count();
      (is_ours ? n_ours : n_bare) += n;
      (is_ours ? s_ours : s_bare) += s;
    }
  }
  g_ours_rps = static_cast<double>(n_ours) / s_ours;
  g_bare_rps = static_cast<double>(n_bare) / s_bare;
  state.counters["ours_req_per_s"] = g_ours_rps;
  state.counters["bare_req_per_s"] = g_bare_rps;
  state.counters["ours_over_bare"] = g_bare_rps / g_ours_rps;
}
BENCHMARK(BM_FlatOut_OursVsBare)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

struct AnswerFigures {
  std::string name;
  Percentiles p;
};
std::vector<AnswerFigures> g_answer;

// FC04 of the whole input block, MBAP + PDU, answered onto one end of a
// socketpair and drained from the other: the server's own work per request
// (framing, copy, reply build, send) with no scheduler in between.
void answer_path(benchmark::State& state, bool is_ours, bool flat_out_publisher) {
  OurServer& s = ours();
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
    state.SkipWithError("socketpair failed");
    return;
  }
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", kOurPort);  // the TCP backend only builds and sends
  modbus_set_socket(ctx, sv[0]);
  const int n = static_cast<int>(product_map()->input_size());
  modbus_mapping_t* mapping = modbus_mapping_new(0, 0, 0, n);
  const std::uint8_t req[12] = {0, 1, 0, 0, 0, 6, 1, 0x04, 0, 0, 0, static_cast<std::uint8_t>(n)};
  std::atomic<bool> stop{false};
  std::thread swapper;
  if (flat_out_publisher) {
    swapper = std::thread([&] {
      for (int i = 0; !stop; ++i) {
        s.image.update_input([&](plc::InputUpdate& u) { u.set(plc::names::result_counter, i % 65536); });
      }
    });
  }
  std::vector<double> ns;
  ns.reserve(200000);
  std::uint8_t rsp[MODBUS_TCP_MAX_ADU_LENGTH];
  for (auto _ : state) {
    const auto t0 = Clock::now();
    if (is_ours) {
      benchmark::DoNotOptimize(drivers::modbus::handle_request(ctx, req, sizeof req, s.image, 0));
    } else {
      benchmark::DoNotOptimize(modbus_reply(ctx, req, sizeof req, mapping));
    }
    ns.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    if (::recv(sv[1], rsp, sizeof rsp, 0) != 9 + 2 * n) {
      state.SkipWithError("short reply");
      break;
    }
  }
  stop = true;
  if (swapper.joinable()) swapper.join();
  modbus_set_socket(ctx, -1);
  modbus_free(ctx);
  modbus_mapping_free(mapping);
  ::close(sv[0]);
  ::close(sv[1]);
  const Percentiles p = percentiles(ns);
  state.counters["p50_us"] = p.p50;
  state.counters["p99_us"] = p.p99;
  state.counters["max_us"] = p.max;
  g_answer.push_back({std::string(is_ours ? "ours" : "bare") + (flat_out_publisher ? ", publisher flat out" : ""), p});
}
void BM_AnswerPath_Bare(benchmark::State& state) { answer_path(state, false, false); }
void BM_AnswerPath_Ours(benchmark::State& state) { answer_path(state, true, false); }
void BM_AnswerPath_Ours_PublisherFlatOut(benchmark::State& state) { answer_path(state, true, true); }
BENCHMARK(BM_AnswerPath_Bare)->Iterations(100000)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_AnswerPath_Ours)->Iterations(100000)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_AnswerPath_Ours_PublisherFlatOut)->Iterations(100000)->UseRealTime()->Unit(benchmark::kMicrosecond);

void print_summary() {
  std::printf("\nload average at start %s, at end %s (%u CPUs)\n", g_load_start.c_str(), load_average().c_str(),
              std::thread::hardware_concurrency());
  std::printf("FC04 round trip of the whole input block (%d registers), each client polling every 10 ms,\n"
              "publisher swapping results at 100 Hz, the same clients polling ours and bare back to back:\n",
              product_map()->input_size());
  std::printf("%-8s %-6s %6s %8s %8s %9s %8s %10s\n", "clients", "server", "polls", "p50_us", "p99_us", "p99.9_us",
              "max_us", ">300us_%");
  for (const PollFigures& f : g_poll) {
    for (const auto& [name, p] : {std::pair{"ours", f.ours}, std::pair{"bare", f.bare}}) {
      std::printf("%-8d %-6s %6zu %8.0f %8.0f %9.0f %8.0f %10.2f\n", f.clients, name, p.n, p.p50, p.p99, p.p999, p.max,
                  100.0 * p.over_target);
    }
    if (f.bare.p50 > 0 && f.bare.p99 > 0) {
      std::printf("%-8d %-6s %6s %8.2f %8.2f %9.2f %8s %10s (ours/bare; target p99 < 300 us)\n", f.clients, "ratio",
                  "", f.ours.p50 / f.bare.p50, f.ours.p99 / f.bare.p99, f.ours.p999 / f.bare.p999, "", "");
    }
  }
  if (!g_answer.empty()) {
    std::printf("answer path alone (FC04 of the whole block onto a socketpair, no wake-up):\n");
    double bare_p50 = 0;
    for (const AnswerFigures& a : g_answer) {
      if (a.name == "bare") bare_p50 = a.p.p50;
    }
    for (const AnswerFigures& a : g_answer) {
      std::printf("  %-28s p50 %5.2f us  p99 %5.2f us  max %7.1f us  (%zu calls)", a.name.c_str(), a.p.p50, a.p.p99,
                  a.p.max, a.p.n);
      if (bare_p50 > 0) std::printf("  p50 ours/bare %.2f", a.p.p50 / bare_p50);
      std::printf("\n");
    }
  }
  if (g_ours_rps > 0 && g_bare_rps > 0) {
    std::printf("flat out, one client, full input block: ours %.0f req/s, bare libmodbus %.0f req/s, "
                "time per request ours/bare = %.3f (target < 1.3)\n",
                g_ours_rps, g_bare_rps, g_bare_rps / g_ours_rps);
  }
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_level(spdlog::level::warn);
  g_load_start = load_average();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  print_summary();
  benchmark::Shutdown();
  return 0;
}
