// The soft PLC's CAN boundary against the real contract: the box's frames are
// built by plc_interface's encode_frame from a real register image (what the
// box's CAN bridge sends), and the PLC's frames are taken by write_frame into
// a real register image (what the bridge does on reception).
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/can_map.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"
#include "tdh/sim/plc/can_contract_io.hpp"
#include "tdh/sim/plc/contract_io.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

namespace tdh::sim::plc {
namespace {

namespace names = tdh::plc::names;
using tdh::plc::CanPayload;
const std::string kMap = std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml";

std::string hex(const CanPayload& p) {
  std::string s;
  char b[3];
  for (int i = 0; i < p.dlc; ++i) {
    std::snprintf(b, sizeof b, "%02X", p.data[static_cast<std::size_t>(i)]);
    s += b;
  }
  return s;
}

struct CanFixture : ::testing::Test {
  std::shared_ptr<const tdh::plc::RegisterMap> map = tdh::plc::load_register_map(kMap);
  std::shared_ptr<const tdh::plc::CanMap> can = tdh::plc::load_can_map(kMap, map);
  std::shared_ptr<const ContractCodec> codec = std::make_shared<const ContractCodec>(map, vision::JointLimits{});
  tdh::plc::RegisterImage box{map};
  CanVisionFrames frames{can, codec};

  void publish(std::uint32_t counter, double t1, double d2, double t3) {
    box.update_input([&](tdh::plc::InputUpdate& u) {
      u.set_bit(names::status, names::bit_online, true);
      u.set_bit(names::status, names::bit_results_valid, true);
      u.set_bit(names::status, names::bit_target_in_reach, true);
      u.set_bit(names::status, names::bit_plc_link_ok, true);
      u.set(names::result_counter, counter);
      u.set(names::vision_heartbeat, 300 + counter);
      u.set(names::setpoint_theta1, t1);
      u.set(names::setpoint_d2, d2);
      u.set(names::setpoint_theta3, t3);
      u.set(names::grab_x, 0.1);
      u.set(names::grab_y, 1.7);
      u.set(names::grab_z, 0.0);
      u.set(names::cmd_ack_seq, 12);
      u.set(names::cmd_ack_command, static_cast<double>(tdh::plc::Command::calib_start));
      u.set(names::cmd_state, static_cast<double>(tdh::plc::CommandState::completed));
    });
  }
  const tdh::plc::CanFrameDef& def(std::string_view name) const { return *can->find(name); }
  CanPayload encoded(std::string_view name) const { return tdh::plc::encode_frame(def(name), *box.input()); }
  // Every frame the box sends, received at t_s.
  void receive_all(double t_s) {
    for (const auto& f : can->frames()) {
      if (f.direction == tdh::plc::CanDirection::tx) {
        ASSERT_TRUE(frames.receive(f.id, f.extended, tdh::plc::encode_frame(f, *box.input()), t_s)) << f.name;
      }
    }
  }
};

TEST_F(CanFixture, TheBoxFramesDecodeToWhatModbusGivesWithinTheCanResolution) {
  publish(41, 0.25, 0.812345, -1.5);
  receive_all(10.0);
  const VisionInput c = frames.decode(10.01);
  const VisionInput m = codec->decode_input(box.input()->words());
  EXPECT_TRUE(c.link_ok);
  EXPECT_EQ(c.online, m.online);
  EXPECT_TRUE(c.results_valid);
  EXPECT_TRUE(c.target_in_reach);
  EXPECT_TRUE(c.plc_link_ok);
  EXPECT_FALSE(c.calibrating);
  EXPECT_EQ(c.result_counter, 41u);
  EXPECT_EQ(c.vision_heartbeat, 341u);
  ASSERT_TRUE(c.setpoint_valid);
  // 0.2 mrad and 0.5 mm steps on CAN (the map's can: section).
  EXPECT_NEAR(c.setpoint.theta1_rad, 0.25, 1e-4);
  EXPECT_NEAR(c.setpoint.d2_m, 0.812345, 2.5e-4);
  EXPECT_NEAR(c.setpoint.theta3_rad, -1.5, 1e-4);
  ASSERT_TRUE(c.grab_valid);
  EXPECT_NEAR(c.grab_point_m.x(), 0.1, 2.5e-4);
  EXPECT_NEAR(c.grab_point_m.y(), 1.7, 2.5e-4);
  EXPECT_EQ(c.cmd_ack_seq, 12);
  EXPECT_EQ(c.cmd_ack_command, VisionCommand::calib_start);
  EXPECT_EQ(c.cmd_state, CommandState::completed);
}

TEST_F(CanFixture, TheAccuracyTestReachesThePlcWithItsRmsForTheAcceptRule) {
  // The PLC's ACCEPT rule reads rms and max (scenario accept_max_rms_mm,
  // accept_max_error_mm): over CAN both must arrive, not only over Modbus.
  publish(3, 0.1, 0.8, -1.5);
  box.update_input([&](tdh::plc::InputUpdate& u) {
    u.set(names::accuracy_mae, 0.00045);
    u.set(names::accuracy_max, 0.00191);
    u.set(names::accuracy_rms, 0.00053);
  });
  receive_all(4.0);
  const VisionInput in = frames.decode(4.0);
  EXPECT_NEAR(in.accuracy_mae_m, 0.00045, 1e-5);
  EXPECT_NEAR(in.accuracy_max_m, 0.00191, 1e-5);
  EXPECT_NEAR(in.accuracy_rms_m, 0.00053, 1e-5);
}

TEST_F(CanFixture, InvalidAndOutOfRangeSetPointsAreNotObeyed) {
  // NaN on the box: the invalid code on the wire.
  publish(7, std::nan(""), 0.8, -1.5);
  receive_all(1.0);
  EXPECT_FALSE(frames.decode(1.0).setpoint_valid);

  // A code one step beyond the contract range that is not the invalid code.
  publish(8, 0.1, 0.8, -1.5);
  CanPayload p = encoded("vision_result_joints");
  const auto& sig = def("vision_result_joints").signals[0];
  ASSERT_EQ(sig.name, names::setpoint_theta1);
  const auto beyond = static_cast<std::uint64_t>(sig.raw_max + 1);
  ASSERT_NE(beyond, sig.invalid_raw.value_or(0));
  tdh::plc::insert_raw(sig, beyond, p.data);
  ASSERT_TRUE(frames.receive(def("vision_result_joints").id, false, p, 2.0));
  receive_all(2.0);
  ASSERT_TRUE(frames.decode(2.0).setpoint_valid);  // receive_all sent the good frame last
  ASSERT_TRUE(frames.receive(def("vision_result_joints").id, false, p, 2.01));
  EXPECT_FALSE(frames.decode(2.01).setpoint_valid);

  // Inside the contract but beyond this robot's joint limits.
  publish(9, 0.1, 1.6, -1.5);  // d2 beyond the default 1.4 m
  receive_all(3.0);
  const VisionInput in = frames.decode(3.0);
  EXPECT_TRUE(in.link_ok);
  EXPECT_FALSE(in.setpoint_valid);
}

TEST_F(CanFixture, FramesOlderThanTwoAndAHalfPeriodsAreStale) {
  publish(5, 0.2, 0.9, -1.4);
  receive_all(100.0);
  ASSERT_DOUBLE_EQ(def("vision_heartbeat").period_s, 0.1);
  EXPECT_TRUE(frames.decode(100.249).link_ok);
  EXPECT_TRUE(frames.decode(100.249).setpoint_valid);
  const VisionInput late = frames.decode(100.251);
  EXPECT_FALSE(late.link_ok);
  EXPECT_FALSE(late.setpoint_valid);
  EXPECT_FALSE(late.results_valid);

  // Heartbeat and status keep coming, the result frames stop: the link is up
  // but there is no set-point to obey.
  for (std::string_view n : {"vision_heartbeat", "vision_status"}) {
    ASSERT_TRUE(frames.receive(def(n).id, false, encoded(n), 100.3));
  }
  const VisionInput hb_only = frames.decode(100.31);
  EXPECT_TRUE(hb_only.link_ok);
  EXPECT_FALSE(hb_only.setpoint_valid);
  EXPECT_FALSE(hb_only.grab_valid);
  EXPECT_NEAR(*frames.age_s("vision_result_joints", 100.31), 0.31, 1e-9);
  EXPECT_FALSE(frames.age_s("no_such_frame", 100.31));
}

TEST_F(CanFixture, ResultFramesOfAnotherResultAreLeftOut) {
  publish(20, 0.2, 0.9, -1.4);
  receive_all(5.0);
  const CanPayload grab20 = encoded("vision_result_grab");
  publish(21, 0.21, 0.9, -1.4);
  ASSERT_TRUE(frames.receive(def("vision_result_joints").id, false, encoded("vision_result_joints"), 5.03));
  // The grab frame of result 21 has not arrived yet.
  VisionInput in = frames.decode(5.03);
  EXPECT_EQ(in.result_counter, 21u);
  EXPECT_TRUE(in.setpoint_valid);
  EXPECT_FALSE(in.grab_valid);
  ASSERT_TRUE(frames.receive(def("vision_result_grab").id, false, encoded("vision_result_grab"), 5.031));
  in = frames.decode(5.031);
  EXPECT_TRUE(in.grab_valid);
  // An old grab frame arriving late is again not this snapshot's.
  ASSERT_TRUE(frames.receive(def("vision_result_grab").id, false, grab20, 5.032));
  EXPECT_FALSE(frames.decode(5.032).grab_valid);
}

TEST_F(CanFixture, ForeignIdsAndShortFramesAreRefused) {
  CanPayload p;
  p.dlc = 8;
  EXPECT_FALSE(frames.receive(0x7FF, false, p, 0.0));
  EXPECT_FALSE(frames.receive(def("plc_encoder").id, false, p, 0.0));  // the PLC's own frame
  publish(1, 0.1, 0.8, -1.5);
  CanPayload hb = encoded("vision_heartbeat");
  hb.dlc = 4;
  EXPECT_FALSE(frames.receive(def("vision_heartbeat").id, false, hb, 0.0));
  EXPECT_FALSE(frames.decode(0.0).link_ok);
}

TEST(CanPlcFrames, EncoderFrameHasTheDocumentedBytesAndTheBoxTakesIt) {
  auto map = tdh::plc::load_register_map(kMap);
  auto can = tdh::plc::load_can_map(kMap, map);
  PlcOutputs out;
  out.encoder = {1.0, 2.0, -0.5};
  out.encoder_counter = 65536 + 9;  // the 16-bit sample counter wraps
  const auto& enc = *can->find("plc_encoder");
  const CanPayload p = CanPlcFrames::encode(enc, out);
  // The same bytes as `tdh-regs can send plc_encoder encoder_theta1=1.0 encoder_d2=2 encoder_theta3=-0.5 encoder_counter=9`.
  EXPECT_EQ(hex(p), "8813A00F3CF60900");

  tdh::plc::RegisterImage box(map);
  ASSERT_TRUE(tdh::plc::write_frame(enc, p, box, 1000).ok());
  out.plc_heartbeat = 4242;
  out.command = VisionCommand::calib_done;
  out.command_seq = 17;
  out.gripper_height_m = 0.0125;
  for (std::string_view n : {"plc_heartbeat", "plc_command", "plc_setup"}) {
    const auto w = tdh::plc::write_frame(*can->find(n), CanPlcFrames::encode(*can->find(n), out), box, 2000);
    ASSERT_TRUE(w.ok()) << n << ": " << tdh::plc::to_string(w.status);
  }
  const auto h = box.holding();
  EXPECT_NEAR(h->get(names::encoder_theta1).value, 1.0, 1e-6);
  EXPECT_NEAR(h->get(names::encoder_d2).value, 2.0, 1e-6);
  EXPECT_NEAR(h->get(names::encoder_theta3).value, -0.5, 1e-6);
  EXPECT_EQ(h->get(names::encoder_counter).code, 9u);
  EXPECT_EQ(h->get(names::plc_heartbeat).code, 4242u);
  EXPECT_EQ(h->get(names::command).code, static_cast<std::uint32_t>(tdh::plc::Command::calib_done));
  EXPECT_EQ(h->get(names::command_seq).code, 17u);
  EXPECT_NEAR(h->get(names::gripper_height).value, 0.0125, 1e-9);

  // An encoder value the contract cannot carry goes out as the invalid code
  // and the box refuses the frame, as a Modbus write out of range.
  out.encoder.theta1_rad = 7.0;
  EXPECT_FALSE(tdh::plc::write_frame(enc, CanPlcFrames::encode(enc, out), box, 3000).ok());
  out.encoder.theta1_rad = std::nan("");
  EXPECT_FALSE(tdh::plc::write_frame(enc, CanPlcFrames::encode(enc, out), box, 3000).ok());
}

TEST(CanPlcFrames, PeriodicFramesAtTheMapPeriodOthersOnChangeAndRefreshed) {
  auto map = tdh::plc::load_register_map(kMap);
  auto can = tdh::plc::load_can_map(kMap, map);
  CanPlcFrames tx(can);
  PlcOutputs out;
  out.encoder = {0.0, 0.8, -1.5};
  std::map<std::string, int> sent;
  std::vector<PlcFrame> frames;
  // One second of 10 ms scans with a little jitter; the command changes once at 0.3 s.
  for (int k = 0; k < 100; ++k) {
    const double t = 50.0 + 0.01 * k + ((k % 3) - 1) * 0.0004;
    out.plc_heartbeat = static_cast<std::uint16_t>(k);
    out.encoder_counter = static_cast<std::uint32_t>(k);
    if (k == 30) {
      out.command = VisionCommand::calib_start;
      out.command_seq = 1;
    }
    frames.clear();
    tx.due(t, out, &frames);
    for (const auto& f : frames) ++sent[f.def->name];
  }
  EXPECT_EQ(sent["plc_encoder"], 100);   // period_ms 10: every scan
  EXPECT_EQ(sent["plc_heartbeat"], 10);  // period_ms 100
  // On change: at the start, at the change (0.3 s) and 0.5 s after the change.
  EXPECT_EQ(sent["plc_command"], 3);
  EXPECT_EQ(sent["plc_setup"], 2);  // start, refresh at 0.5 s
  EXPECT_EQ(sent.count("plc_reference"), 0u);  // no reference step: no pose frame
  EXPECT_EQ(sent.count("plc_job"), 0u);  // no job's pipe size yet: the box would refuse its invalid code
}

// The job's pipe size and the reference step's pose over CAN, as the
// holding registers pipe_diameter and reference_pose take them over Modbus:
// a PLC on CAN alone can change the job and run CALIB_REFERENCE.
TEST(CanPlcFrames, JobAndReferenceFramesCarryThePipeSizeAndThePose) {
  auto map = tdh::plc::load_register_map(kMap);
  auto can = tdh::plc::load_can_map(kMap, map);
  ASSERT_NE(can->find("plc_job"), nullptr);
  ASSERT_NE(can->find("plc_reference"), nullptr);
  EXPECT_EQ(can->find("plc_job")->id, 0x130u);
  EXPECT_EQ(can->find("plc_reference")->id, 0x131u);
  PlcOutputs out;
  out.pipe_diameter_m = 0.0889;
  out.reference_pose = 3;
  const auto& job = *can->find("plc_job");
  const auto& ref = *can->find("plc_reference");
  EXPECT_EQ(hex(CanPlcFrames::encode(job, out)), "7903");  // 889 x 0.1 mm, little-endian
  EXPECT_EQ(hex(CanPlcFrames::encode(ref, out)), "0300");
  tdh::plc::RegisterImage box(map);
  ASSERT_TRUE(tdh::plc::write_frame(job, CanPlcFrames::encode(job, out), box, 1000).ok());
  ASSERT_TRUE(tdh::plc::write_frame(ref, CanPlcFrames::encode(ref, out), box, 1000).ok());
  EXPECT_NEAR(box.holding()->get(names::pipe_diameter).value, 0.0889, 1e-9);
  EXPECT_EQ(box.holding()->get(names::reference_pose).code, 3u);
  // Outside the holding register's range (0.05-0.14 m; poses 0-1000): the
  // frame is refused, naming the entry, and the value stays.
  const tdh::plc::WriteResult big = tdh::plc::write_frame(job, CanPayload{2, {0xD0, 0x07}}, box, 2000);  // 0.2 m
  EXPECT_FALSE(big.ok());
  ASSERT_NE(big.entry, nullptr);
  EXPECT_EQ(big.entry->name, "pipe_diameter");
  EXPECT_FALSE(tdh::plc::write_frame(ref, CanPayload{2, {0xE9, 0x03}}, box, 2000).ok());  // pose 1001
  EXPECT_NEAR(box.holding()->get(names::pipe_diameter).value, 0.0889, 1e-9);
  EXPECT_EQ(box.holding()->get(names::reference_pose).code, 3u);
  // Sent once the PLC knows the job's size, and again when it changes.
  CanPlcFrames tx(can);
  std::vector<PlcFrame> frames;
  out.pipe_diameter_m = std::nan("");
  tx.due(1.0, out, &frames);
  EXPECT_TRUE(std::none_of(frames.begin(), frames.end(), [](const PlcFrame& f) { return f.def->name == "plc_job"; }));
  out.pipe_diameter_m = 0.0730;
  out.reference_pose = 0;
  frames.clear();
  tx.due(1.01, out, &frames);
  EXPECT_TRUE(std::any_of(frames.begin(), frames.end(), [](const PlcFrame& f) { return f.def->name == "plc_job"; }));
  // The pose frame from the first pose on, and its 0 when the tool moves on.
  auto pose_sent = [&](double t) {
    frames.clear();
    tx.due(t, out, &frames);
    return std::any_of(frames.begin(), frames.end(), [](const PlcFrame& f) { return f.def->name == "plc_reference"; });
  };
  EXPECT_FALSE(pose_sent(1.02));
  out.reference_pose = 1;
  EXPECT_TRUE(pose_sent(1.03));
  out.reference_pose = 0;
  EXPECT_TRUE(pose_sent(1.04));
}

}  // namespace
}  // namespace tdh::sim::plc
