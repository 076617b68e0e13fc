// SocketCAN tests on a real kernel CAN stack. They run only inside the test
// VM (tests/vm), where vcan0 and vcan1 are up and can-utils are on PATH.
#include "tdh/drivers/can/can_bridge.hpp"
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/drivers/can/socketcan.hpp"
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/handshake.hpp"
#include "tdh/plc/names.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <sstream>
#include <thread>

namespace tdh::drivers::can {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

std::string map_file() { return std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml"; }

std::shared_ptr<const plc::RegisterMap> registers() {
  static const auto r = plc::load_register_map(map_file());
  return r;
}

std::shared_ptr<const plc::CanMap> can_map() {
  static const auto m = plc::load_can_map(map_file(), registers());
  return m;
}

SocketCan open_or_die(SocketCanOptions o) {
  std::string err;
  std::optional<SocketCan> s = SocketCan::open(o, &err);
  if (!s) {
    ADD_FAILURE() << err;
    std::abort();
  }
  return std::move(*s);
}

SocketCanOptions on(const std::string& iface) {
  SocketCanOptions o;
  o.iface = iface;
  return o;
}

int sh(const std::string& cmd) { return std::system(cmd.c_str()); }

// iproute2's ip and tc. The VM's busybox shell prefers its own applets of the
// same names to PATH, and busybox tc knows no plug qdisc, so name the path.
std::string iproute2(const std::string& tool) {
  const std::string path = "/usr/local/bin/" + tool;
  return ::access(path.c_str(), X_OK) == 0 ? path : tool;
}

// Receives one data frame within the timeout.
std::optional<Received> receive_one(SocketCan& s, std::chrono::milliseconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (!s.wait_readable(10ms)) continue;
    Received r;
    if (s.receive(r) == IoStatus::ok) return r;
  }
  return std::nullopt;
}

// Raw payload of a candump -L line "(1.000) vcan0 180#A50918FC...".
struct DumpLine {
  double time_s = 0;
  std::uint32_t id = 0;
  plc::CanPayload payload;
};
std::optional<DumpLine> parse_dump(const std::string& line) {
  DumpLine d;
  char iface[32];
  char frame[64];
  if (std::sscanf(line.c_str(), "(%lf) %31s %63s", &d.time_s, iface, frame) != 3) return std::nullopt;
  const std::string f = frame;
  const auto hash = f.find('#');
  if (hash == std::string::npos) return std::nullopt;
  d.id = static_cast<std::uint32_t>(std::stoul(f.substr(0, hash), nullptr, 16));
  const std::string hex = f.substr(hash + 1);
  d.payload.dlc = static_cast<std::uint8_t>(hex.size() / 2);
  for (std::size_t i = 0; i < hex.size() / 2 && i < 8; ++i) {
    d.payload.data[i] = static_cast<std::uint8_t>(std::stoul(hex.substr(2 * i, 2), nullptr, 16));
  }
  return d;
}

TEST(SocketCanVm, SendAndReceiveWithKernelTimestamps) {
  SocketCan rx = open_or_die(on("vcan0"));
  SocketCan tx = open_or_die(on("vcan0"));
  CanFrame f;
  f.id = 0x123;
  f.dlc = 3;
  f.data = {0xDE, 0xAD, 0xBE};
  ASSERT_EQ(tx.send(f), IoStatus::ok);
  const auto r = receive_one(rx, 1000ms);
  ASSERT_TRUE(r.has_value());
  EXPECT_FALSE(r->is_error);
  EXPECT_EQ(r->frame.id, 0x123u);
  EXPECT_EQ(r->frame.dlc, 3);
  EXPECT_EQ(r->frame.data[2], 0xBE);
  const auto now = std::chrono::system_clock::now().time_since_epoch();
  const auto age = std::chrono::duration_cast<std::chrono::nanoseconds>(now) - r->kernel_time_ns;
  EXPECT_GT(r->kernel_time_ns.count(), 0);
  EXPECT_GE(age.count(), 0);
  EXPECT_LT(age, 2s);
  Received none;
  EXPECT_EQ(rx.receive(none), IoStatus::would_block);
}

TEST(SocketCanVm, ReceiveFiltersPassOnlyTheirIds) {
  SocketCanOptions o = on("vcan0");
  o.filters = {CanFilter{0x110, 0x7FF, false}, CanFilter{0x1ABCDE0, 0x1FFFFFF0, true}};
  SocketCan rx = open_or_die(o);
  SocketCan tx = open_or_die(on("vcan0"));
  CanFrame f;
  f.dlc = 1;
  for (std::uint32_t id : {0x111u, 0x110u}) {
    f.id = id;
    ASSERT_EQ(tx.send(f), IoStatus::ok);
  }
  f.id = 0x1ABCDE5;
  f.extended = true;
  ASSERT_EQ(tx.send(f), IoStatus::ok);
  f.id = 0x110;  // 29-bit 0x110 must not pass the 11-bit filter
  ASSERT_EQ(tx.send(f), IoStatus::ok);
  const auto a = receive_one(rx, 1000ms);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->frame.id, 0x110u);
  EXPECT_FALSE(a->frame.extended);
  const auto b = receive_one(rx, 1000ms);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->frame.id, 0x1ABCDE5u);
  EXPECT_TRUE(b->frame.extended);
  EXPECT_FALSE(receive_one(rx, 100ms).has_value());
}

// vcan has no controller, so the test injects the error frames a controller
// driver would raise (bus-off, error-passive, restarted) from a raw socket.
TEST(SocketCanVm, ErrorFramesBecomeBusState) {
  CanLink link(on("vcan0"));
  ASSERT_TRUE(link.ensure_open(Clock::now())) << link.last_error();
  const int raw = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(raw, 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(if_nametoindex("vcan0"));
  ASSERT_EQ(::bind(raw, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  auto inject = [&](canid_t cls, std::uint8_t ctrl) {
    can_frame e{};
    e.can_id = CAN_ERR_FLAG | cls;
    e.len = CAN_ERR_DLC;
    e.data[1] = ctrl;
    ASSERT_EQ(::write(raw, &e, sizeof(e)), static_cast<ssize_t>(sizeof(e)));
  };
  auto drain = [&] {
    Received r;
    const auto end = Clock::now() + 500ms;
    while (Clock::now() < end) {
      link.wait_readable(20ms);
      if (link.receive(r, Clock::now()) == IoStatus::ok) return r;
    }
    return Received{};
  };
  inject(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE);
  EXPECT_TRUE(drain().is_error);
  EXPECT_EQ(link.bus_state(), BusState::error_passive);
  inject(CAN_ERR_BUSOFF, 0);
  drain();
  EXPECT_EQ(link.bus_state(), BusState::bus_off);
  inject(CAN_ERR_RESTARTED, 0);
  const Received r = drain();
  EXPECT_TRUE(r.error.restarted);
  EXPECT_EQ(link.bus_state(), BusState::error_active);
  EXPECT_EQ(link.stats().rx_error_frames, 3u);
  EXPECT_EQ(link.stats().rx_frames, 0u);
  ::close(raw);
}

TEST(CanLinkVm, ReopensAfterTheInterfaceGoesDownAndUp) {
  CanLink tx(on("vcan1"), 50ms);
  CanLink rx(on("vcan1"), 50ms);
  ASSERT_TRUE(tx.ensure_open(Clock::now()));
  ASSERT_TRUE(rx.ensure_open(Clock::now()));
  CanFrame f;
  f.id = 0x42;
  f.dlc = 2;
  std::uint16_t seq = 0;
  auto pump = [&](std::chrono::milliseconds d) {
    const auto end = Clock::now() + d;
    std::uint16_t last_rx = 0;
    while (Clock::now() < end) {
      f.data[0] = static_cast<std::uint8_t>(seq & 0xFF);
      f.data[1] = static_cast<std::uint8_t>(seq >> 8);
      tx.send(f, Clock::now());
      ++seq;
      Received r;
      while (rx.receive(r, Clock::now()) == IoStatus::ok) {
        if (!r.is_error) last_rx = static_cast<std::uint16_t>(r.frame.data[0] | (r.frame.data[1] << 8));
      }
      std::this_thread::sleep_for(5ms);
    }
    return last_rx;
  };
  EXPECT_GT(pump(200ms), 0);
  ASSERT_EQ(sh(iproute2("ip") + " link set vcan1 down"), 0);
  pump(300ms);
  EXPECT_GE(tx.stats().link_losses, 1u);
  EXPECT_GT(tx.stats().tx_dropped_link_down, 0u);
  EXPECT_FALSE(tx.is_open());
  const std::uint16_t seq_at_up = seq;
  ASSERT_EQ(sh(iproute2("ip") + " link set vcan1 up"), 0);
  const std::uint16_t last = pump(500ms);
  EXPECT_GT(last, seq_at_up) << "no frame sent after the interface came back was received";
  EXPECT_TRUE(tx.is_open());
  EXPECT_EQ(tx.stats().reopens, 1u);
  EXPECT_EQ(rx.stats().reopens, 1u);
  std::printf("[ info ] down/up: tx %llu sent, %llu dropped while down, link losses %llu, reopens %llu\n",
              static_cast<unsigned long long>(tx.stats().tx_frames),
              static_cast<unsigned long long>(tx.stats().tx_dropped_link_down),
              static_cast<unsigned long long>(tx.stats().link_losses),
              static_cast<unsigned long long>(tx.stats().reopens));
}

// A plugged queueing discipline holds every frame, as a controller that cannot
// get onto a busy bus does: sends must fail fast and be counted, never block.
TEST(CanLinkVm, FullTransmitQueueDropsWithoutBlocking) {
  ASSERT_EQ(sh(iproute2("tc") + " qdisc add dev vcan1 root plug limit 64"), 0);
  CanLink tx(on("vcan1"));
  CanFrame f;
  f.id = 0x43;
  f.dlc = 8;
  const auto t0 = Clock::now();
  int full = 0;
  for (int i = 0; i < 2000; ++i) {
    const IoStatus st = tx.send(f, Clock::now());
    if (st == IoStatus::queue_full || st == IoStatus::would_block) ++full;
  }
  const double elapsed_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  EXPECT_GT(full, 0);
  EXPECT_EQ(tx.stats().tx_dropped_queue_full, static_cast<std::uint64_t>(full));
  EXPECT_GT(tx.stats().tx_frames, 0u);
  EXPECT_TRUE(tx.is_open());
  std::printf("[ info ] queue full: %llu sent, %llu dropped, 2000 sends took %.1f ms\n",
              static_cast<unsigned long long>(tx.stats().tx_frames),
              static_cast<unsigned long long>(tx.stats().tx_dropped_queue_full), elapsed_ms);
  EXPECT_EQ(sh(iproute2("tc") + " qdisc del dev vcan1 root"), 0);
  // Released queue: sending works again on the same socket.
  EXPECT_EQ(tx.send(f, Clock::now()), IoStatus::ok);
}

// The bridge in a thread of its own, as the service runs it.
class BridgeRunner {
 public:
  BridgeRunner(plc::RegisterImage& image, const std::string& iface)
      : link_(bridge_socket_options(*can_map(), iface), 50ms), bridge_(can_map(), image, link_) {
    thread_ = std::jthread([this](std::stop_token st) { bridge_.run(st); });
  }
  // Stops the thread; stats are read only after this.
  const CanBridge& stop() {
    thread_.request_stop();
    if (thread_.joinable()) thread_.join();
    return bridge_;
  }
  ~BridgeRunner() { stop(); }

 private:
  CanLink link_;
  CanBridge bridge_;
  std::jthread thread_;
};

void publish_result(plc::RegisterImage& image, double x, double y, double z, int counter) {
  image.update_input([&](plc::InputUpdate& u) {
    u.set(plc::names::grab_x, x);
    u.set(plc::names::grab_y, y);
    u.set(plc::names::grab_z, z);
    u.set(plc::names::setpoint_theta1, 0.75);
    u.set(plc::names::setpoint_d2, 1.5);
    u.set(plc::names::setpoint_theta3, -0.3);
    u.set(plc::names::result_counter, counter);
    u.set_bit(plc::names::status, plc::names::bit_online, true);
    u.set_bit(plc::names::status, plc::names::bit_results_valid, true);
  });
}

TEST(CanBridgeVm, CandumpSeesThePublishedValues) {
  plc::RegisterImage image(registers());
  publish_result(image, 1.2345, -0.5, 0.25, 7);
  // candump runs before the bridge starts, so it sees the very first frames.
  FILE* dump = ::popen("candump -L -n 6 -T 5000 vcan0,180:7FF,181:7FF,190:7FF 2>&1", "r");
  ASSERT_NE(dump, nullptr);
  std::this_thread::sleep_for(300ms);
  BridgeRunner runner(image, "vcan0");
  std::vector<DumpLine> lines;
  char buf[256];
  while (std::fgets(buf, sizeof(buf), dump) != nullptr) {
    if (auto d = parse_dump(buf)) lines.push_back(*d);
  }
  ::pclose(dump);
  ASSERT_EQ(lines.size(), 6u);
  bool grab = false, joints = false, status = false;
  for (const DumpLine& l : lines) {
    const plc::CanFrameDef* f = can_map()->find_id(l.id, false);
    ASSERT_NE(f, nullptr);
    const plc::DecodedFrame d = plc::decode_frame(*f, l.payload);
    ASSERT_TRUE(d.dlc_ok);
    if (f->name == "vision_result_grab") {
      // The bytes on the wire, independent of our decoder: 2469, -1000, 500, counter 7.
      const std::array<std::uint8_t, 8> wire{0xA5, 0x09, 0x18, 0xFC, 0xF4, 0x01, 0x07, 0x00};
      EXPECT_EQ(l.payload.data, wire);
      EXPECT_NEAR(d.signals[0].value, 1.2345, 0.00025);
      EXPECT_NEAR(d.signals[1].value, -0.5, 1e-9);
      grab = true;
    } else if (f->name == "vision_result_joints") {
      EXPECT_NEAR(d.signals[0].value, 0.75, 0.0001);
      EXPECT_NEAR(d.signals[1].value, 1.5, 0.00025);
      EXPECT_NEAR(d.signals[2].value, -0.3, 0.0001);
      EXPECT_EQ(d.signals[3].raw, 7u);
      joints = true;
    } else if (f->name == "vision_status") {
      // Motorola: status word big-endian in bytes 0..1, online | results_valid = 0x0003.
      EXPECT_EQ(l.payload.data[0], 0x00);
      EXPECT_EQ(l.payload.data[1], 0x03);
      status = true;
    }
  }
  EXPECT_TRUE(grab && joints && status);
}

TEST(CanBridgeVm, NewResultIsSentAtOnceNotAtTheNextPeriod) {
  plc::RegisterImage image(registers());
  publish_result(image, 0.1, 0.2, 0.3, 1);
  BridgeRunner runner(image, "vcan0");
  std::this_thread::sleep_for(250ms);
  SocketCanOptions o = on("vcan0");
  o.filters = {CanFilter{0x180, 0x7FF, false}};
  SocketCan rx = open_or_die(o);
  std::this_thread::sleep_for(30ms);  // just after a periodic frame
  const auto t_pub = std::chrono::system_clock::now();
  publish_result(image, -1.0, 2.0, 0.5, 2);
  std::optional<Received> r;
  for (int i = 0; i < 5; ++i) {
    r = receive_one(rx, 500ms);
    if (r && r->frame.data[6] == 2) break;
  }
  ASSERT_TRUE(r.has_value());
  ASSERT_EQ(r->frame.data[6], 2);
  const double latency_ms =
      std::chrono::duration<double, std::milli>(r->kernel_time_ns - t_pub.time_since_epoch()).count();
  std::printf("[ info ] new result on the bus %.2f ms after publication (period 100 ms)\n", latency_ms);
  const CanBridgeStats& s = runner.stop().stats();
  EXPECT_GE(s.tx_on_change, 3u);  // grab, joints and axis frames
}

TEST(CanBridgeVm, CansendFramesUpdateTheRegisterImage) {
  plc::RegisterImage image(registers());
  std::atomic<int> listener_calls{0};
  image.set_holding_listener([&](const plc::HoldingWrite&) { ++listener_calls; });
  BridgeRunner runner(image, "vcan0");
  std::this_thread::sleep_for(100ms);
  // theta1 1.0 rad (5000), d2 2.0 m (4000), theta3 -0.5 rad (-2500), counter 9.
  ASSERT_EQ(sh("cansend vcan0 110#8813A00F3CF60900"), 0);
  // Command CALIB_START (1), sequence 5, parameter -2.
  ASSERT_EQ(sh("cansend vcan0 100#010500FEFFFFFF"), 0);
  // The job's pipe size, 88.9 mm (889), and the reference step's pose 3.
  ASSERT_EQ(sh("cansend vcan0 130#7903"), 0);
  ASSERT_EQ(sh("cansend vcan0 131#0300"), 0);
  const auto end = Clock::now() + 2s;
  while (Clock::now() < end && (image.holding()->get(plc::names::encoder_counter).code != 9 ||
                                image.holding()->get(plc::names::command_seq).code != 5 ||
                                image.holding()->get(plc::names::reference_pose).code != 3)) {
    std::this_thread::sleep_for(10ms);
  }
  auto h = image.holding();
  EXPECT_EQ(h->get(plc::names::encoder_counter).code, 9u);
  EXPECT_NEAR(h->get(plc::names::encoder_theta1).value, 1.0, 1e-9);
  EXPECT_NEAR(h->get(plc::names::encoder_d2).value, 2.0, 1e-9);
  EXPECT_NEAR(h->get(plc::names::encoder_theta3).value, -0.5, 1e-9);
  EXPECT_EQ(h->get(plc::names::command).code, 1u);
  EXPECT_EQ(h->get(plc::names::command_seq).code, 5u);
  EXPECT_NEAR(h->get(plc::names::command_param).value, -2.0, 1e-9);
  EXPECT_NEAR(h->get(plc::names::pipe_diameter).value, 0.0889, 1e-9);
  EXPECT_EQ(h->get(plc::names::reference_pose).code, 3u);
  // The receive time is the kernel's, on the image's steady clock: in the recent past.
  const std::int64_t t = h->entry_time_ns(*image.map().id(plc::names::encoder_counter));
  EXPECT_GT(t, 0);
  EXPECT_LE(t, plc::RegisterImage::now_ns());
  EXPECT_GT(t, plc::RegisterImage::now_ns() - 3'000'000'000);

  // theta1 raw 0x7D00 = 6.4 rad is outside the range: refused whole, counter unchanged.
  ASSERT_EQ(sh("cansend vcan0 110#007DA00F3CF60A00"), 0);
  // An ID that is not an rx frame of the map is ignored.
  ASSERT_EQ(sh("cansend vcan0 7FF#00"), 0);
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(image.holding()->get(plc::names::encoder_counter).code, 9u);
  const CanBridgeStats& s = runner.stop().stats();
  EXPECT_EQ(s.rx_accepted, 4u);
  EXPECT_EQ(s.rx_refused, 1u);
  EXPECT_NE(s.last_refusal.find("encoder_theta1"), std::string::npos) << s.last_refusal;
  EXPECT_EQ(listener_calls.load(), 4);
  // 0x7FF is filtered out in the kernel (receive filters on the map's rx IDs).
  EXPECT_EQ(s.rx_ignored, 0u);
}

TEST(CanBridgeVm, BridgeSurvivesInterfaceDownUp) {
  plc::RegisterImage image(registers());
  publish_result(image, 0.1, 0.2, 0.3, 1);
  BridgeRunner runner(image, "vcan1");
  std::this_thread::sleep_for(200ms);
  ASSERT_EQ(sh(iproute2("ip") + " link set vcan1 down"), 0);
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(sh(iproute2("ip") + " link set vcan1 up"), 0);
  CanLink rx(on("vcan1"));
  ASSERT_TRUE(rx.ensure_open(Clock::now()));
  publish_result(image, 0.4, 0.5, 0.6, 2);
  bool seen = false;
  const auto end = Clock::now() + 2s;
  Received r;
  while (!seen && Clock::now() < end) {
    rx.wait_readable(20ms);
    while (rx.receive(r, Clock::now()) == IoStatus::ok) {
      if (!r.is_error && r.frame.id == 0x180 && r.frame.data[6] == 2) seen = true;
    }
  }
  EXPECT_TRUE(seen) << "no result frame after vcan1 came back";
  const CanBridge& b = runner.stop();
  EXPECT_GE(b.link().stats().link_losses, 1u);
  EXPECT_GE(b.link().stats().reopens, 1u);
  EXPECT_GT(b.stats().tx_failed, 0u);
}

// The PLC side of the handshake over CAN only: heartbeat frames make
// plc_link_ok, a command frame reaches Handshake::on_holding, and its
// acknowledgement goes back in vision_status. The handshake code is the one
// the Modbus server uses; it sees only the register image.
TEST(CanBridgeVm, HandshakeRunsOverCan) {
  plc::RegisterImage image(registers());
  plc::Handshake hs;
  std::atomic<bool> stop{false};
  std::atomic<int> commands{0};
  std::atomic<int> last_seq{-1};
  auto now_s = [] { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); };
  // The service tick: holding block in, handshake registers out, 100 Hz.
  std::thread service([&] {
    while (!stop) {
      const double t = now_s();
      if (auto cmd = hs.on_holding(*image.holding(), t)) {
        ++commands;
        last_seq = cmd->seq;
        hs.completed(cmd->seq);
      }
      image.update_input([&](plc::InputUpdate& u) { hs.write(u, t); });
      std::this_thread::sleep_for(10ms);
    }
  });
  BridgeRunner runner(image, "vcan0");
  SocketCanOptions po = on("vcan0");
  po.filters = {CanFilter{0x190, 0x7FF, false}, CanFilter{0x701, 0x7FF, false}};
  CanLink plc(po);
  ASSERT_TRUE(plc.ensure_open(Clock::now()));
  const plc::CanFrameDef& hb = *can_map()->find("plc_heartbeat");
  const plc::CanFrameDef& cmd = *can_map()->find("plc_command");
  const plc::CanFrameDef& status = *can_map()->find("vision_status");
  const plc::CanFrameDef& vhb = *can_map()->find("vision_heartbeat");
  auto send = [&](const plc::CanFrameDef& f, std::initializer_list<std::pair<std::string, double>> values) {
    plc::CanPayload p;
    p.dlc = f.dlc;
    for (const auto& [name, v] : values) {
      const plc::CanSignal& s = *std::find_if(f.signals.begin(), f.signals.end(),
                                              [&](const plc::CanSignal& x) { return x.name == name; });
      plc::insert_raw(s, plc::encode_signal(s, v).raw, p.data);
    }
    CanFrame fr;
    fr.id = f.id;
    fr.dlc = p.dlc;
    fr.data = p.data;
    return plc.send(fr, Clock::now());
  };
  bool link_ok_seen = false, ack_seen = false, echo_seen = false;
  std::uint16_t beat = 100;
  const auto end = Clock::now() + 5s;
  auto next_beat = Clock::now();
  int sent_cmd = 0;
  while (Clock::now() < end && !(link_ok_seen && ack_seen && echo_seen)) {
    if (Clock::now() >= next_beat) {
      ASSERT_EQ(send(hb, {{"plc_heartbeat", ++beat}}), IoStatus::ok);
      next_beat += 50ms;
    }
    // Once the link is up, issue CALIB_START once with a new sequence number.
    if (link_ok_seen && sent_cmd == 0) {
      ASSERT_EQ(send(cmd, {{"command", 1}, {"command_seq", 41}, {"command_param", 0}}), IoStatus::ok);
      ++sent_cmd;
    }
    plc.wait_readable(10ms);
    Received r;
    while (plc.receive(r, Clock::now()) == IoStatus::ok) {
      if (r.is_error) continue;
      plc::CanPayload p{r.frame.dlc, r.frame.data};
      if (r.frame.id == status.id) {
        const plc::DecodedFrame d = plc::decode_frame(status, p);
        const std::uint64_t bits = d.signals[0].raw;
        if ((bits >> 10) & 1u) link_ok_seen = true;  // plc_link_ok
        // cmd_ack_seq 41 with cmd_state COMPLETED (2)
        if (d.signals[2].raw == 41 && d.signals[4].raw == 2) ack_seen = true;
      } else if (r.frame.id == vhb.id) {
        const plc::DecodedFrame d = plc::decode_frame(vhb, p);
        if (d.signals[1].raw >= 101 && d.signals[1].raw <= beat) echo_seen = true;  // plc_heartbeat_echo
      }
    }
  }
  stop = true;
  service.join();
  EXPECT_TRUE(link_ok_seen) << "plc_link_ok never set by CAN heartbeats";
  EXPECT_TRUE(echo_seen) << "plc_heartbeat_echo never carried a CAN heartbeat";
  EXPECT_TRUE(ack_seen) << "CALIB_START seq 41 never acknowledged as COMPLETED";
  EXPECT_EQ(commands.load(), 1);
  EXPECT_EQ(last_seq.load(), 41);
}

// Cyclic period jitter of the heartbeat frame, from kernel receive
// timestamps. Informative (TCG emulation adds its own jitter); the test only
// checks that the frame keeps its period on average.
TEST(CanBridgeVm, CyclicPeriodJitter) {
  plc::RegisterImage image(registers());
  SocketCanOptions o = on("vcan0");
  o.filters = {CanFilter{0x701, 0x7FF, false}};
  SocketCan rx = open_or_die(o);
  BridgeRunner runner(image, "vcan0");
  std::vector<double> t_s;
  const auto end = Clock::now() + 3s;
  while (Clock::now() < end && t_s.size() < 26) {
    if (auto r = receive_one(rx, 300ms)) t_s.push_back(std::chrono::duration<double>(r->kernel_time_ns).count());
  }
  ASSERT_GE(t_s.size(), 11u);
  std::vector<double> dt;
  for (std::size_t i = 1; i < t_s.size(); ++i) dt.push_back((t_s[i] - t_s[i - 1]) * 1000.0);
  const double mean = std::accumulate(dt.begin(), dt.end(), 0.0) / static_cast<double>(dt.size());
  double var = 0;
  for (double d : dt) var += (d - mean) * (d - mean);
  const double sd = std::sqrt(var / static_cast<double>(dt.size()));
  const auto [mn, mx] = std::minmax_element(dt.begin(), dt.end());
  std::printf("[ info ] vision_heartbeat period (100 ms nominal) over %zu intervals: mean %.3f ms, sd %.3f ms, "
              "min %.3f ms, max %.3f ms\n",
              dt.size(), mean, sd, *mn, *mx);
  EXPECT_NEAR(mean, 100.0, 20.0);
}

}  // namespace
}  // namespace tdh::drivers::can
