#include "tdh/drivers/can/can_bridge.hpp"
#include "tdh/drivers/can/can_link.hpp"
#include "tdh/drivers/can/socketcan.hpp"

#include <linux/can.h>
#include <linux/can/error.h>

#include <gtest/gtest.h>

namespace tdh::drivers::can {
namespace {

TEST(CanErrorFrame, BusOffOutranksControllerBits) {
  std::array<std::uint8_t, 8> d{};
  d[1] = CAN_ERR_CRTL_TX_PASSIVE;
  const CanErrorFrame e = decode_error_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL, d);
  ASSERT_TRUE(e.state.has_value());
  EXPECT_EQ(*e.state, BusState::bus_off);
}

TEST(CanErrorFrame, ControllerStatesAndCounters) {
  std::array<std::uint8_t, 8> d{};
  d[1] = CAN_ERR_CRTL_RX_PASSIVE;
  d[6] = 12;
  d[7] = 130;
  CanErrorFrame e = decode_error_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, d);
  EXPECT_EQ(e.state, BusState::error_passive);
  EXPECT_EQ(e.tx_error_count, 12);
  EXPECT_EQ(e.rx_error_count, 130);
  d[1] = CAN_ERR_CRTL_TX_WARNING;
  EXPECT_EQ(decode_error_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, d).state, BusState::error_warning);
  d[1] = CAN_ERR_CRTL_ACTIVE;
  EXPECT_EQ(decode_error_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, d).state, BusState::error_active);
}

TEST(CanErrorFrame, RestartReturnsToErrorActive) {
  const CanErrorFrame e = decode_error_frame(CAN_ERR_FLAG | CAN_ERR_RESTARTED, {});
  EXPECT_TRUE(e.restarted);
  EXPECT_EQ(e.state, BusState::error_active);
}

TEST(CanErrorFrame, ProtocolErrorsDoNotChangeTheState) {
  const CanErrorFrame e = decode_error_frame(CAN_ERR_FLAG | CAN_ERR_PROT | CAN_ERR_ACK, {});
  EXPECT_TRUE(e.protocol_violation);
  EXPECT_TRUE(e.no_ack);
  EXPECT_FALSE(e.state.has_value());
}

TEST(CanClock, KernelTimeMapsOntoTheSteadyClock) {
  // Received 2 ms before "now" on the realtime clock -> 2 ms before steady now.
  EXPECT_EQ(kernel_time_to_steady_ns(1'000'000'000'000, 1'000'002'000'000, 50'000'000), 48'000'000);
  // A realtime step backwards must not put the frame into the future.
  EXPECT_EQ(kernel_time_to_steady_ns(1'000'002'000'000, 1'000'000'000'000, 50'000'000), 50'000'000);
}

// Without a usable interface the link never blocks: sends are dropped and
// counted, and it retries at most once per retry period. (On this host there
// is no AF_CAN at all; in the VM the interface name does not exist.)
TEST(CanLink, MissingInterfaceDropsAndCountsWithoutBlocking) {
  SocketCanOptions o;
  o.iface = "nocan9";
  CanLink link(o, std::chrono::milliseconds{100});
  const auto t0 = CanLink::Clock::now();
  CanFrame f;
  f.id = 0x123;
  f.dlc = 1;
  EXPECT_EQ(link.send(f, t0), IoStatus::link_down);
  EXPECT_EQ(link.send(f, t0 + std::chrono::milliseconds{1}), IoStatus::link_down);
  EXPECT_EQ(link.stats().tx_dropped_link_down, 2u);
  EXPECT_FALSE(link.is_open());
  EXPECT_FALSE(link.last_error().empty());
  Received r;
  EXPECT_EQ(link.receive(r, t0), IoStatus::link_down);
}

TEST(SocketCan, RejectsBadInterfaceNames) {
  std::string err;
  SocketCanOptions o;
  o.iface = "";
  EXPECT_FALSE(SocketCan::open(o, &err).has_value());
  EXPECT_NE(err.find("bad CAN interface name"), std::string::npos);
  o.iface = "a_name_longer_than_ifnamsiz";
  EXPECT_FALSE(SocketCan::open(o, &err).has_value());
}

}  // namespace
}  // namespace tdh::drivers::can

#include "tdh/config/config_error.hpp"
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/can/can_config.hpp"

namespace tdh::drivers::can {
namespace {

TEST(CanBusConfig, DefaultsAndValues) {
  const auto empty = config::YamlReader::load_string("can: {}\n", "v.yaml").child("can");
  const CanBusConfig d = load_can_bus_config(empty);
  EXPECT_FALSE(d.enabled);
  EXPECT_EQ(d.iface, "can0");
  EXPECT_EQ(d.retry_period(), std::chrono::milliseconds{200});
  const auto set =
      config::YamlReader::load_string("can: {enabled: true, iface: vcan1, reopen_retry_s: 0.05}\n", "v.yaml").child("can");
  const CanBusConfig c = load_can_bus_config(set);
  EXPECT_TRUE(c.enabled);
  EXPECT_EQ(c.iface, "vcan1");
  EXPECT_EQ(c.retry_period(), std::chrono::milliseconds{50});
}

TEST(CanBusConfig, ErrorsNameFileAndKey) {
  const auto bad = config::YamlReader::load_string("can: {iface: a_name_longer_than_16}\n", "v.yaml").child("can");
  try {
    load_can_bus_config(bad);
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("v.yaml: can.iface"), std::string::npos) << e.what();
  }
  const auto typo = config::YamlReader::load_string("can: {ifac: can0}\n", "v.yaml").child("can");
  EXPECT_THROW(load_can_bus_config(typo), config::ConfigError);
}

}  // namespace
}  // namespace tdh::drivers::can
