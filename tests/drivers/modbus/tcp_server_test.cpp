// The TCP server against libmodbus' own client on 127.0.0.1 (ports 15020-15029).
#include "tdh/drivers/modbus/client.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/names.hpp"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <map>
#include <thread>

namespace tdh::drivers::modbus {
namespace {

namespace n = plc::names;

std::shared_ptr<const plc::RegisterMap> product_map() {
  static auto map = plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return map;
}

class TcpServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // Each test case runs as its own ctest process, possibly in parallel: one port each.
    static const std::map<std::string, std::uint16_t> ports{
        {"WholeInputBlockInOneReadMatchesTheSnapshot", 15021}, {"WritesReachTheImageAndReadBackWithFc03", 15022},
        {"ExceptionCodes", 15023}, {"GarbageOnOneConnectionLeavesTheOtherServed", 15024},
        {"TruncatedFrameIsDroppedAfterTheFrameTimeout", 15025}, {"WrongLengthFrameIsDropped", 15026},
        {"ClientsOverTheMaximumAreRefusedAndIdleOnesClosed", 15027}, {"ConcurrentClientsNeverSeeATornResult", 15028}};
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    port = ports.at(name);
    image.update_input([](plc::InputUpdate& u) {
      u.set(n::grab_x, 1.2345);
      u.set(n::grab_y, -0.5);
      u.set(n::result_counter, 7);
    });
    cfg.bind = "127.0.0.1";
    cfg.port = port;
    cfg.max_clients = 3;
    // The refusal test holds three silent clients while a fourth connects: a
    // short idle timeout would close one first on a loaded machine (CI runs
    // the VM beside it) and let the fourth in.
    cfg.idle_timeout_s = name == "ClientsOverTheMaximumAreRefusedAndIdleOnesClosed" ? 2.0 : 0.5;
    cfg.frame_timeout_s = 0.2;
    server = std::make_unique<TcpServer>(image, cfg);
    server->start();
  }
  Client client() {
    Client c = Client::tcp("127.0.0.1", server->port());
    c.set_response_timeout(1.0);
    EXPECT_TRUE(c.connect().ok());
    return c;
  }
  std::uint16_t port = 0;
  plc::RegisterImage image{product_map()};
  TcpServerConfig cfg;
  std::unique_ptr<TcpServer> server;
};

TEST_F(TcpServerTest, WholeInputBlockInOneReadMatchesTheSnapshot) {
  Client c = client();
  std::vector<std::uint16_t> words(product_map()->input_size());
  ASSERT_TRUE(c.read_input(0, words).ok());
  auto snap = image.input();
  EXPECT_TRUE(std::equal(words.begin(), words.end(), snap->words().begin()));
  EXPECT_EQ(words[4], 0x0000);  // grab_x = 12345, high word first
  EXPECT_EQ(words[5], 12345);
  EXPECT_EQ(words[2], 7);
}

TEST_F(TcpServerTest, WritesReachTheImageAndReadBackWithFc03) {
  Client c = client();
  const auto* t1 = product_map()->find(n::encoder_theta1);
  std::uint16_t v[2] = {0x0007, 0xA120};  // 0.5 rad
  ASSERT_TRUE(c.write_registers(t1->address, v).ok());
  EXPECT_DOUBLE_EQ(image.holding()->get(n::encoder_theta1).value, 0.5);
  ASSERT_TRUE(c.write_register(product_map()->find(n::plc_heartbeat)->address, 42).ok());
  std::vector<std::uint16_t> hold(product_map()->holding_size());
  ASSERT_TRUE(c.read_holding(0, hold).ok());
  EXPECT_EQ(hold[0], 42);
  EXPECT_EQ(hold[t1->address + 1], 0xA120);
  EXPECT_EQ(server->stats().writes, 2u);
}

TEST_F(TcpServerTest, ExceptionCodes) {
  Client c = client();
  const auto& map = *product_map();
  std::vector<std::uint16_t> words(2);
  // 02: beyond the input block.
  Status st = c.read_input(map.input_size() - 1, words);
  EXPECT_EQ(st.kind, Status::Kind::exception);
  EXPECT_EQ(st.exception, 2);
  // 03: quantity 0 is not allowed (libmodbus' client refuses to send it, so go raw).
  std::uint8_t q0[] = {1, 0x04, 0x00, 0x00, 0x00, 0x00};
  std::uint8_t rsp[MODBUS_TCP_MAX_ADU_LENGTH];
  ASSERT_GT(modbus_send_raw_request(c.raw(), q0, sizeof q0), 0);
  ASSERT_EQ(modbus_receive_confirmation(c.raw(), rsp), 9);  // MBAP + function | 0x80 + code
  EXPECT_EQ(rsp[7], 0x84);
  EXPECT_EQ(rsp[8], 3);
  // 01: read coils is not served.
  std::uint8_t coils[] = {1, 0x01, 0x00, 0x00, 0x00, 0x01};
  ASSERT_GT(modbus_send_raw_request(c.raw(), coils, sizeof coils), 0);
  ASSERT_EQ(modbus_receive_confirmation(c.raw(), rsp), 9);
  EXPECT_EQ(rsp[7], 0x81);
  EXPECT_EQ(rsp[8], 1);
  // 02: read-only holding entry, and half of a 32-bit entry.
  st = c.write_register(map.find("holding_map_version")->address, 2);
  EXPECT_EQ(st.exception, 2);
  st = c.write_register(map.find(n::encoder_d2)->address, 1);
  EXPECT_EQ(st.exception, 2);
  // 03: out of range (command_param 2000000 > 1000000) and an undefined command.
  std::uint16_t big[2] = {0x001E, 0x8480};
  st = c.write_registers(map.find(n::command_param)->address, big);
  EXPECT_EQ(st.exception, 3);
  st = c.write_register(map.find(n::command)->address, 77);
  EXPECT_EQ(st.exception, 3);
  EXPECT_EQ(image.holding()->get(n::command_param).value, 0.0);
  // The connection is still served after exceptions.
  EXPECT_TRUE(c.read_input(0, words).ok());
}

int raw_connect(std::uint16_t port) {
  int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  return fd;
}

bool closed_by_peer(int fd, double within_s) {
  timeval tv{0, static_cast<int>(within_s * 1e6)};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char b[64];
  ssize_t r = ::recv(fd, b, sizeof b, 0);
  return r == 0;
}

TEST_F(TcpServerTest, GarbageOnOneConnectionLeavesTheOtherServed) {
  Client good = client();
  int bad = raw_connect(server->port());
  const char junk[] = "GET / HTTP/1.0\r\n\r\n";
  ASSERT_GT(::send(bad, junk, sizeof junk - 1, 0), 0);
  EXPECT_TRUE(closed_by_peer(bad, 1.0));
  ::close(bad);
  std::vector<std::uint16_t> words(product_map()->input_size());
  EXPECT_TRUE(good.read_input(0, words).ok());
  EXPECT_GE(server->stats().dropped, 1u);
}

TEST_F(TcpServerTest, TruncatedFrameIsDroppedAfterTheFrameTimeout) {
  Client good = client();
  int bad = raw_connect(server->port());
  const std::uint8_t half[] = {0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x01, 0x04};  // 8 of 12 bytes
  ASSERT_GT(::send(bad, half, sizeof half, 0), 0);
  std::vector<std::uint16_t> words(product_map()->input_size());
  EXPECT_TRUE(good.read_input(0, words).ok());  // served meanwhile
  EXPECT_TRUE(closed_by_peer(bad, 1.5));
  ::close(bad);
}

TEST_F(TcpServerTest, WrongLengthFrameIsDropped) {
  int bad = raw_connect(server->port());
  // MBAP says 8 bytes follow, FC04 needs 6: inconsistent.
  const std::uint8_t frame[] = {0x00, 0x01, 0x00, 0x00, 0x00, 0x08, 0x01, 0x04, 0x00, 0x00, 0x00, 0x01, 0xAA, 0xBB};
  ASSERT_GT(::send(bad, frame, sizeof frame, 0), 0);
  EXPECT_TRUE(closed_by_peer(bad, 1.0));
  ::close(bad);
}

TEST_F(TcpServerTest, ClientsOverTheMaximumAreRefusedAndIdleOnesClosed) {
  Client a = client(), b = client(), c3 = client();
  std::vector<std::uint16_t> words(4);
  ASSERT_TRUE(c3.read_input(0, words).ok());
  int extra = raw_connect(server->port());
  EXPECT_TRUE(closed_by_peer(extra, 1.0));
  ::close(extra);
  EXPECT_EQ(server->stats().refused, 1u);
  // After the idle timeout (2 s here) the silent clients are closed; polled
  // for up to 6 s, as the server thread may run late on a loaded machine.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(6);
  while ((server->stats().idle_closed < 3u || server->stats().active != 0u) &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_GE(server->stats().idle_closed, 3u);
  EXPECT_EQ(server->stats().active, 0u);
}

// Four clients read the whole block while a publisher swaps results whose
// fields all change together: every reply must come from one result.
TEST_F(TcpServerTest, ConcurrentClientsNeverSeeATornResult) {
  std::atomic<bool> stop{false}, published{false};
  std::thread publisher([&] {
    for (int i = 0; !stop; ++i) {
      const double v = (i % 2) ? 6.5536 : -6.5537;  // every word of the i32 differs
      image.update_input([&](plc::InputUpdate& u) {
        u.set(n::grab_x, v);
        u.set(n::grab_y, v);
        u.set(n::grab_z, v);
      });
      published = true;
    }
  });
  // The readers start after the first of these results: the fixture's own
  // earlier result (other values in each field) is not a torn one.
  while (!published) std::this_thread::yield();
  std::atomic<int> torn{0}, reads{0};
  std::vector<std::thread> readers;
  for (int k = 0; k < 3; ++k) {
    readers.emplace_back([&] {
      Client c = Client::tcp("127.0.0.1", server->port());
      ASSERT_TRUE(c.connect().ok());
      std::vector<std::uint16_t> w(product_map()->input_size());
      for (int i = 0; i < 300; ++i) {
        if (!c.read_input(0, w).ok()) continue;
        ++reads;
        const bool same = w[4] == w[6] && w[4] == w[8] && w[5] == w[7] && w[5] == w[9];
        const bool whole = (w[4] == 0x0001 && w[5] == 0x0000) || (w[4] == 0xFFFE && w[5] == 0xFFFF);
        if (!same || !whole) ++torn;
      }
    });
  }
  for (auto& t : readers) t.join();
  stop = true;
  publisher.join();
  EXPECT_GT(reads.load(), 800);
  EXPECT_EQ(torn.load(), 0);
}

}  // namespace
}  // namespace tdh::drivers::modbus
