// The register boundary with the real register map and the real register
// image of the contract (tdh_plc_interface): what the box publishes decodes
// to the values the PLC obeys; malformed words are flagged and not obeyed.
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/sim/plc/contract_io.hpp"
#include "tdh/sim/plc/fieldbus.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tdh::sim::plc {
namespace {

namespace names = tdh::plc::names;
const std::string kMap = std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml";

struct Fixture : ::testing::Test {
  std::shared_ptr<const tdh::plc::RegisterMap> map = tdh::plc::load_register_map(kMap);
  vision::JointLimits limits;
  ContractCodec codec{map, limits};
  tdh::plc::RegisterImage image{map};

  std::vector<std::uint16_t> publish(double t1, double d2, double t3) {
    image.update_input([&](tdh::plc::InputUpdate& u) {
      u.set_bit(names::status, names::bit_online, true);
      u.set_bit(names::status, names::bit_results_valid, true);
      u.set_bit(names::status, names::bit_target_in_reach, true);
      u.set(names::result_counter, 41);
      u.set(names::vision_heartbeat, 9);
      u.set(names::setpoint_theta1, t1);
      u.set(names::setpoint_d2, d2);
      u.set(names::setpoint_theta3, t3);
      u.set(names::grab_x, 0.1);
      u.set(names::grab_y, 1.7);
      u.set(names::grab_z, 0.0);
    });
    auto w = image.input()->words();
    return {w.begin(), w.end()};
  }
  std::uint16_t addr(std::string_view n) const { return map->find(n)->address; }
};

TEST_F(Fixture, PublishedResultDecodesToTheValuesWithinTheirResolution) {
  const auto block = publish(0.25, 0.812345, -1.5);
  const VisionInput in = codec.decode_input(block);
  EXPECT_TRUE(in.link_ok);
  EXPECT_TRUE(in.online);
  EXPECT_TRUE(in.results_valid);
  EXPECT_TRUE(in.target_in_reach);
  EXPECT_FALSE(in.calibrating);
  EXPECT_EQ(in.result_counter, 41u);
  EXPECT_EQ(in.vision_heartbeat, 9u);
  ASSERT_TRUE(in.setpoint_valid);
  EXPECT_NEAR(in.setpoint.theta1_rad, 0.25, 1e-6);
  EXPECT_NEAR(in.setpoint.d2_m, 0.812345, 1e-5);
  EXPECT_NEAR(in.setpoint.theta3_rad, -1.5, 1e-6);
  EXPECT_NEAR(in.grab_point_m.y(), 1.7, 1e-4);
}

TEST_F(Fixture, InvalidCodeIsNotObeyed) {
  auto block = publish(0.25, 0.8, -1.5);
  // The box publishes the invalid code (0x80000000) for a NaN set-point.
  block[addr(names::setpoint_d2)] = 0x8000;
  block[addr(names::setpoint_d2) + 1] = 0x0000;
  EXPECT_FALSE(codec.decode_input(block).setpoint_valid);
}

TEST_F(Fixture, CodeOutsideTheContractRangeIsNotObeyed) {
  auto block = publish(0.25, 0.8, -1.5);
  // theta1 = 7.0 rad: a valid i32 but outside the entry's range [-6.3, 6.3].
  const auto code = static_cast<std::uint32_t>(7000000);
  block[addr(names::setpoint_theta1)] = static_cast<std::uint16_t>(code >> 16);
  block[addr(names::setpoint_theta1) + 1] = static_cast<std::uint16_t>(code & 0xFFFF);
  EXPECT_FALSE(codec.decode_input(block).setpoint_valid);
}

TEST_F(Fixture, SetpointOutsideTheRobotsJointLimitsIsNotObeyed) {
  // d2 = 2.0 m is inside the contract's range but beyond the robot's 1.4 m.
  EXPECT_FALSE(codec.decode_input(publish(0.25, 2.0, -1.5)).setpoint_valid);
  EXPECT_TRUE(codec.decode_input(publish(0.25, 1.4, -1.5)).setpoint_valid);
}

TEST_F(Fixture, ShortBlockIsALinkFailure) {
  auto block = publish(0.25, 0.8, -1.5);
  block.resize(3);
  EXPECT_FALSE(codec.decode_input(block).link_ok);
}

TEST_F(Fixture, HoldingBlockIsAcceptedByTheBoxsImage) {
  PlcOutputs o;
  o.plc_heartbeat = 77;
  o.encoder = {0.1, 0.75, -1.6};
  o.encoder_counter = 65537;  // wraps to 1 in the u16 register
  o.encoder_time_s = 1234.5;
  o.command = VisionCommand::calib_start;
  o.command_seq = 5;
  const auto words = codec.encode_holding(o);
  ASSERT_EQ(words.size(), codec.holding_write_size());
  EXPECT_EQ(words.size(), 16u);  // heartbeat .. gripper_height; the read-only map version after it is left alone
  // The whole block in one write, as the box's Modbus server would take an FC16.
  const auto wr = image.write_holding(0, words, tdh::plc::RegisterImage::now_ns());
  ASSERT_TRUE(wr.ok()) << tdh::plc::to_string(wr.status) << " at " << wr.address;
  const auto h = image.holding();
  EXPECT_NEAR(h->get(names::encoder_d2).value, 0.75, 1e-5);
  EXPECT_NEAR(h->get(names::encoder_theta3).value, -1.6, 1e-6);
  EXPECT_EQ(h->get(names::encoder_counter).code, 1u);
  EXPECT_EQ(h->get(names::plc_heartbeat).code, 77u);
  EXPECT_EQ(h->get(names::command).code, 1u);
  EXPECT_EQ(h->get(names::command_seq).code, 5u);
}

TEST(VisionUrl, ParsesTcpAndRtuAndRejectsGarbage) {
  std::string err;
  auto t = parse_vision_url("tcp://127.0.0.1:15100", &err);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->kind, VisionUrl::Kind::tcp);
  EXPECT_EQ(t->host, "127.0.0.1");
  EXPECT_EQ(t->port, 15100);
  auto r = parse_vision_url("rtu:/dev/ttyS1?baud=115200&parity=E", &err);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, VisionUrl::Kind::rtu);
  EXPECT_EQ(r->device, "/dev/ttyS1");
  EXPECT_EQ(r->baud, 115200);
  EXPECT_EQ(r->parity, 'E');
  EXPECT_FALSE(parse_vision_url("tcp://127.0.0.1", &err));
  EXPECT_NE(err.find("PORT"), std::string::npos);
  EXPECT_FALSE(parse_vision_url("tcp://127.0.0.1:99999", &err));
  EXPECT_FALSE(parse_vision_url("rtu:/dev/ttyS1?baud=fast", &err));
  EXPECT_FALSE(parse_vision_url("http://x:1", &err));
}

TEST(VisionUrl, UnreachableBoxFailsWithinTheConnectTimeout) {
  std::string err;
  auto u = parse_vision_url("tcp://127.0.0.1:15199", &err);  // nothing listens there
  ASSERT_TRUE(u);
  auto map = tdh::plc::load_register_map(kMap);
  auto codec = std::make_shared<const ContractCodec>(map, vision::JointLimits{});
  auto link = make_vision_link(*u, codec, {0.5, 0.05, 0.5});
  EXPECT_FALSE(link->open(&err));
  EXPECT_NE(err.find("127.0.0.1:15199"), std::string::npos) << err;
}

}  // namespace
}  // namespace tdh::sim::plc
