// Modbus TCP server figures on loopback (ports 15050-15051):
//  - round trip of a full input-block read (FC04, 45 registers), p50/p99,
//    with 1 and 4 clients each polling every 10 ms while a publisher swaps
//    results at 100 Hz (target p99 < 300 us);
//  - requests/s of one client flat out against our server and against a
//    bare libmodbus loop (modbus_receive + modbus_reply on a modbus_mapping)
//    in the same run, and the ratio bare/ours (target: ours costs < 1.3x).
#include "tdh/drivers/modbus/client.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/names.hpp"

#include <benchmark/benchmark.h>
#include <spdlog/spdlog.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

namespace {

using namespace tdh;
using Clock = std::chrono::steady_clock;

constexpr std::uint16_t kOurPort = 15050;
constexpr std::uint16_t kBarePort = 15051;

std::shared_ptr<const plc::RegisterMap> product_map() {
  static auto map = plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return map;
}

struct OurServer {
  plc::RegisterImage image{product_map()};
  drivers::modbus::TcpServer server{image, [] {
                                      drivers::modbus::TcpServerConfig c;
                                      c.bind = "127.0.0.1";
                                      c.port = kOurPort;
                                      c.max_clients = 8;
                                      return c;
                                    }()};
  OurServer() { server.start(); }
};

OurServer& ours() {
  static OurServer s;
  return s;
}

// libmodbus' own server loop, the baseline: one client at a time.
struct BareServer {
  std::thread thread;
  std::atomic<bool> stop{false};
  BareServer() {
    thread = std::thread([this] {
      modbus_t* ctx = modbus_new_tcp("127.0.0.1", kBarePort);
      modbus_mapping_t* mapping = modbus_mapping_new(0, 0, 0, product_map()->input_size());
      int listen_fd = modbus_tcp_listen(ctx, 1);
      std::uint8_t req[MODBUS_TCP_MAX_ADU_LENGTH];
      while (!stop) {
        int fd = modbus_tcp_accept(ctx, &listen_fd);
        if (fd < 0) break;
        for (;;) {
          int rc = modbus_receive(ctx, req);
          if (rc > 0) {
            modbus_reply(ctx, req, rc, mapping);
          } else if (rc < 0) {
            break;
          }
        }
        ::close(fd);
      }
      modbus_mapping_free(mapping);
      modbus_free(ctx);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
};

BareServer& bare() {
  static BareServer s;
  return s;
}

double g_ours_rps = 0, g_bare_rps = 0;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

void BM_FullBlockRoundTrip_Poll10ms(benchmark::State& state) {
  OurServer& s = ours();
  const int clients = static_cast<int>(state.range(0));
  constexpr int kPolls = 150;  // 1.5 s per client
  std::atomic<bool> stop_pub{false};
  std::thread publisher([&] {
    for (int i = 0; !stop_pub; ++i) {
      s.image.update_input([&](plc::InputUpdate& u) {
        u.set(plc::names::grab_x, 0.001 * (i % 1000));
        u.set(plc::names::result_counter, i % 65536);
      });
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  std::vector<double> all;
  for (auto _ : state) {
    std::vector<std::vector<double>> lat(clients);
    std::vector<std::thread> threads;
    for (int k = 0; k < clients; ++k) {
      threads.emplace_back([&, k] {
        auto c = drivers::modbus::Client::tcp("127.0.0.1", kOurPort);
        if (!c.connect().ok()) return;
        std::vector<std::uint16_t> w(product_map()->input_size());
        auto next = Clock::now();
        for (int i = 0; i < kPolls; ++i) {
          next += std::chrono::milliseconds(10);
          const auto t0 = Clock::now();
          if (c.read_input(0, w).ok()) {
            lat[k].push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
          }
          std::this_thread::sleep_until(next);
        }
      });
    }
    for (auto& t : threads) t.join();
    for (auto& l : lat) all.insert(all.end(), l.begin(), l.end());
  }
  stop_pub = true;
  publisher.join();
  state.counters["p50_us"] = percentile(all, 0.50);
  state.counters["p99_us"] = percentile(all, 0.99);
  state.counters["max_us"] = percentile(all, 1.0);
  state.counters["polls"] = static_cast<double>(all.size());
}
BENCHMARK(BM_FullBlockRoundTrip_Poll10ms)->Arg(1)->Arg(4)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void flat_out(benchmark::State& state, std::uint16_t port, double& rps_out) {
  auto c = drivers::modbus::Client::tcp("127.0.0.1", port);
  if (!c.connect().ok()) {
    state.SkipWithError("connect failed");
    return;
  }
  std::vector<std::uint16_t> w(product_map()->input_size());
  std::int64_t n = 0;
  const auto t0 = Clock::now();
  for (auto _ : state) {
    if (c.read_input(0, w).ok()) ++n;
  }
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  rps_out = static_cast<double>(n) / s;
  state.counters["req_per_s"] = rps_out;
}

void BM_FlatOut_Ours(benchmark::State& state) {
  ours();
  flat_out(state, kOurPort, g_ours_rps);
}
void BM_FlatOut_BareLibmodbus(benchmark::State& state) {
  bare();
  flat_out(state, kBarePort, g_bare_rps);
}
BENCHMARK(BM_FlatOut_BareLibmodbus)->MinTime(2.0)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_FlatOut_Ours)->MinTime(2.0)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_level(spdlog::level::warn);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  if (g_ours_rps > 0 && g_bare_rps > 0) {
    std::printf("flat out, one client, full input block: ours %.0f req/s, bare libmodbus %.0f req/s, "
                "time per request ours/bare = %.3f (target < 1.3)\n",
                g_ours_rps, g_bare_rps, g_bare_rps / g_ours_rps);
  }
  benchmark::Shutdown();
  bare().stop = true;
  // The bare loop blocks in accept: wake it with one connection.
  auto c = drivers::modbus::Client::tcp("127.0.0.1", kBarePort);
  (void)c.connect();
  c.close();
  bare().thread.join();
  return 0;
}
