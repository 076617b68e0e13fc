#include "tdh/plc/handshake.hpp"
#include "tdh/plc/names.hpp"

#include <gtest/gtest.h>

namespace tdh::plc {
namespace {

namespace n = names;

class HandshakeTest : public ::testing::Test {
 protected:
  std::shared_ptr<const RegisterMap> map = load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  RegisterImage img{map};
  HandshakeConfig cfg{.results_max_age_s = 0.5, .plc_heartbeat_timeout_s = 1.0};
  Handshake hs{cfg};

  void beat(std::uint16_t v) { ASSERT_TRUE(img.write_holding_value(n::plc_heartbeat, v, 0).ok()); }
  void command(Command c, std::uint16_t seq, double param = 0) {
    RegisterImage::NamedValue v[] = {{n::command, static_cast<double>(c)}, {n::command_param, param}, {n::command_seq, static_cast<double>(seq)}};
    ASSERT_TRUE(img.write_holding_values(v, 0).ok());
  }
  std::optional<CommandRequest> tick(double t) { return hs.on_holding(*img.holding(), t); }
  Decoded published(std::string_view name, double t) {
    img.update_input([&](InputUpdate& u) { hs.write(u, t); });
    return img.input()->get(name);
  }
  // Link up with a command-seq baseline of `seq`.
  void link_up(double t, std::uint16_t seq = 0) {
    command(Command::none, seq);
    beat(1);
    tick(t);
    ASSERT_TRUE(hs.plc_link_ok(t));
  }
};

TEST_F(HandshakeTest, HeartbeatWatchdogSetsAndClearsPlcLinkOk) {
  EXPECT_FALSE(hs.plc_link_ok(0.0));
  beat(1);
  tick(0.0);
  EXPECT_TRUE(hs.plc_link_ok(0.5));
  tick(0.9);  // no change
  EXPECT_TRUE(hs.plc_link_ok(1.0));
  EXPECT_FALSE(hs.plc_link_ok(1.01));
  beat(2);
  tick(1.2);
  EXPECT_TRUE(hs.plc_link_ok(1.2));
  EXPECT_EQ(hs.heartbeats_seen(), 2u);
  EXPECT_TRUE(img.input()->get(n::plc_heartbeat_echo).value == 0);
  EXPECT_EQ(published(n::plc_heartbeat_echo, 1.2).value, 2.0);
  EXPECT_TRUE(img.input()->bit(n::status, n::bit_plc_link_ok));
  published(n::status, 5.0);
  EXPECT_FALSE(img.input()->bit(n::status, n::bit_plc_link_ok));
}

TEST_F(HandshakeTest, ResultCounterAndResultsValidAging) {
  hs.on_result(true, 10.0, 10.02);
  EXPECT_EQ(hs.result_counter(), 1);
  EXPECT_TRUE(hs.results_valid(10.3));
  EXPECT_FALSE(hs.results_valid(10.51));  // older than results_max_age_s
  hs.on_result(false, 11.0, 11.0);        // publisher's verdict: not valid
  EXPECT_FALSE(hs.results_valid(11.0));
  EXPECT_EQ(published(n::result_counter, 11.1).value, 2.0);
  EXPECT_NEAR(img.input()->get(n::data_age).value, 0.1, 1e-9);
}

TEST_F(HandshakeTest, StaleCommandAtLinkUpIsOnlyABaseline) {
  command(Command::calib_start, 5);  // left in the PLC's registers before the box started
  beat(1);
  EXPECT_FALSE(tick(0.0).has_value());
  EXPECT_FALSE(tick(0.1).has_value());
  command(Command::calib_start, 6);
  auto req = tick(0.2);
  ASSERT_TRUE(req.has_value());
  EXPECT_EQ(req->command, Command::calib_start);
  EXPECT_EQ(req->seq, 6);
}

TEST_F(HandshakeTest, CommandIsAcknowledgedWithItsSequenceNumber) {
  link_up(0.0, 10);
  command(Command::calib_done, 11);
  auto req = tick(0.1);
  ASSERT_TRUE(req);
  hs.executing(req->seq);
  EXPECT_EQ(published(n::cmd_state, 0.1).value, static_cast<double>(CommandState::executing));
  EXPECT_EQ(img.input()->get(n::cmd_ack_seq).value, 11.0);
  EXPECT_EQ(img.input()->get(n::cmd_ack_command).value, static_cast<double>(Command::calib_done));
  hs.completed(10);  // an older sequence number does not complete the current command
  EXPECT_EQ(hs.command_state(), CommandState::executing);
  hs.failed(11, CommandError::execution_failed);
  EXPECT_EQ(published(n::cmd_state, 0.2).value, static_cast<double>(CommandState::failed));
  EXPECT_EQ(img.input()->get(n::cmd_error).value, static_cast<double>(CommandError::execution_failed));
  EXPECT_FALSE(tick(0.3).has_value());  // same seq: not taken twice
}

TEST_F(HandshakeTest, OutOfRangeParameterIsRefusedAndReported) {
  link_up(0.0);
  command(Command::calib_start, 1, 5);  // below calib_min_samples
  EXPECT_FALSE(tick(0.1).has_value());
  EXPECT_EQ(hs.command_state(), CommandState::refused);
  EXPECT_EQ(published(n::cmd_error, 0.1).value, static_cast<double>(CommandError::parameter_out_of_range));
  EXPECT_EQ(img.input()->get(n::cmd_ack_seq).value, 1.0);
  command(Command::calib_accept, 2, 3);  // commands without a parameter need 0
  EXPECT_FALSE(tick(0.2).has_value());
  EXPECT_EQ(hs.command_error(), CommandError::parameter_out_of_range);
  command(Command::calib_start, 3, 500);
  auto req = tick(0.3);
  ASSERT_TRUE(req);
  EXPECT_EQ(req->param, 500);
}

TEST_F(HandshakeTest, NoCommandsWhileTheLinkIsDown) {
  link_up(0.0);
  command(Command::reset_faults, 1);
  EXPECT_FALSE(tick(2.0).has_value());  // heartbeat stale
  beat(2);
  EXPECT_FALSE(tick(2.1).has_value());  // link back: seq 1 is the new baseline
  command(Command::reset_faults, 2);
  EXPECT_TRUE(tick(2.2).has_value());
}

TEST_F(HandshakeTest, NoneCommandCompletesAtOnce) {
  link_up(0.0, 3);
  command(Command::none, 4);
  EXPECT_FALSE(tick(0.1).has_value());
  EXPECT_EQ(hs.command_state(), CommandState::completed);
  EXPECT_EQ(hs.current_command().seq, 4);
}

}  // namespace
}  // namespace tdh::plc
