// Access control of the Modbus TCP server: the address lists, and real
// clients on 127.0.0.1, 127.0.0.2 and 127.0.0.3 (all of 127/8 is local, so a
// client picks its source address by binding it) against the real server on
// 127.0.0.1 (ports 15600-15609).
#include "tdh/config/yaml_reader.hpp"
#include "tdh/drivers/modbus/access.hpp"
#include "tdh/drivers/modbus/client.hpp"
#include "tdh/drivers/modbus/server.hpp"
#include "tdh/plc/names.hpp"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <map>
#include <thread>
#include <vector>

namespace tdh::drivers::modbus {
namespace {

namespace n = plc::names;

std::uint32_t ip(const char* s) { return *parse_ipv4(s); }

TEST(AddressBlock, HostsAndBlocks) {
  const AddressBlock host = parse_address_block("10.20.0.5");
  EXPECT_EQ(host.prefix, 32);
  EXPECT_TRUE(host.contains(ip("10.20.0.5")));
  EXPECT_FALSE(host.contains(ip("10.20.0.6")));
  const AddressBlock net = parse_address_block("10.20.0.0/24");
  EXPECT_TRUE(net.contains(ip("10.20.0.0")));
  EXPECT_TRUE(net.contains(ip("10.20.0.255")));
  EXPECT_FALSE(net.contains(ip("10.20.1.0")));
  EXPECT_FALSE(net.contains(ip("10.19.255.255")));
  EXPECT_EQ(net.to_string(), "10.20.0.0/24");
  const AddressBlock all = parse_address_block("0.0.0.0/0");
  EXPECT_TRUE(all.contains(ip("255.255.255.255")));
  EXPECT_TRUE(parse_address_block("127.0.0.0/8").contains(ip("127.3.2.1")));
  EXPECT_TRUE(parse_address_block("192.168.1.7/32").contains(ip("192.168.1.7")));
}

TEST(AddressBlock, BadEntriesSayWhatIsWrong) {
  auto message = [](const char* text) {
    try {
      parse_address_block(text);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message("10.20.0.5/24"), "'10.20.0.5/24' has host bits set: write 10.20.0.0/24 for the network or "
                                     "10.20.0.5 for one host");
  EXPECT_EQ(message("10.20.0.0/33"), "'10.20.0.0/33': the prefix length after '/' must be 0..32");
  EXPECT_EQ(message("10.20.0.0/"), "'10.20.0.0/': the prefix length after '/' must be 0..32");
  EXPECT_EQ(message("10.20.0.0/-1"), "'10.20.0.0/-1': the prefix length after '/' must be 0..32");
  EXPECT_EQ(message("plc.local"), "'plc.local' is not an IPv4 address or a.b.c.d/n block");
  EXPECT_EQ(message("10.1"), "'10.1' is not an IPv4 address or a.b.c.d/n block");
  EXPECT_EQ(message("256.1.1.1"), "'256.1.1.1' is not an IPv4 address or a.b.c.d/n block");
}

TEST(AccessPolicy, WritersReadAndAbsentListsLetEveryoneIn) {
  AccessPolicy open;
  EXPECT_TRUE(open.rights_of(ip("10.0.0.1")).write);
  EXPECT_TRUE(open.rights_of(ip("10.0.0.1")).read);

  AccessPolicy writers;
  writers.write_clients = ClientList::parse({"10.20.0.5", "127.0.0.1"});
  EXPECT_TRUE(writers.rights_of(ip("10.20.0.5")).write);
  EXPECT_FALSE(writers.rights_of(ip("10.20.0.6")).write);
  EXPECT_TRUE(writers.rights_of(ip("10.20.0.6")).read);  // read_clients absent: everyone reads

  AccessPolicy both = writers;
  both.read_clients = ClientList::parse({"10.20.1.0/24"});
  EXPECT_TRUE(both.rights_of(ip("10.20.0.5")).read);  // a writer reads
  EXPECT_TRUE(both.rights_of(ip("10.20.1.9")).read);
  EXPECT_FALSE(both.rights_of(ip("10.20.1.9")).write);
  EXPECT_FALSE(both.rights_of(ip("10.20.2.1")).read);

  AccessPolicy readers;  // read_clients alone: the listed hosts read and write
  readers.read_clients = ClientList::parse({"10.20.1.0/24"});
  EXPECT_TRUE(readers.rights_of(ip("10.20.1.9")).write);
  EXPECT_FALSE(readers.rights_of(ip("10.20.2.1")).read);
  EXPECT_FALSE(readers.rights_of(ip("10.20.2.1")).write);

  AccessPolicy nobody;  // an empty list is a list: a read-only box
  nobody.write_clients = ClientList::parse({});
  EXPECT_FALSE(nobody.rights_of(ip("127.0.0.1")).write);
  EXPECT_TRUE(nobody.rights_of(ip("127.0.0.1")).read);
}

TEST(TcpServerConfigKeys, ListsAndLimitFromYaml) {
  const auto root = config::YamlReader::load_string(
      "modbus_tcp:\n  write_clients: [10.20.0.5, 127.0.0.0/8]\n  read_clients: [10.20.1.0/24]\n"
      "  max_clients: 6\n  max_clients_per_address: 2\n",
      "vision.yaml");
  const TcpServerConfig c = load_tcp_server_config(root.child("modbus_tcp"));
  ASSERT_TRUE(c.access.write_clients.has_value());
  EXPECT_EQ(c.access.write_clients->to_string(), "10.20.0.5, 127.0.0.0/8");
  EXPECT_EQ(c.access.read_clients->to_string(), "10.20.1.0/24");
  EXPECT_EQ(c.max_clients_per_address, 2);

  const TcpServerConfig d = load_tcp_server_config(config::YamlReader::load_string("modbus_tcp: {}\n", "v.yaml")
                                                       .child("modbus_tcp"));
  EXPECT_FALSE(d.access.write_clients.has_value());
  EXPECT_FALSE(d.access.read_clients.has_value());
  EXPECT_EQ(d.max_clients_per_address, 4);
}

TEST(TcpServerConfigKeys, ErrorsNameTheFileTheKeyAndTheEntry) {
  auto message = [](const std::string& body) {
    try {
      load_tcp_server_config(config::YamlReader::load_string("modbus_tcp:\n" + body, "vision.yaml").child("modbus_tcp"));
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message("  write_clients: [127.0.0.1, 10.20.0.5/24]\n"),
            "vision.yaml: modbus_tcp.write_clients[1]: '10.20.0.5/24' has host bits set: write 10.20.0.0/24 for "
            "the network or 10.20.0.5 for one host");
  EXPECT_EQ(message("  read_clients: 10.20.0.5\n"),
            "vision.yaml: modbus_tcp.read_clients: expected a list of IPv4 addresses or a.b.c.d/n blocks, e.g. "
            "[10.20.0.5, 10.20.1.0/24]");
  EXPECT_EQ(message("  write_clients: [[10.0.0.1]]\n"),
            "vision.yaml: modbus_tcp.write_clients[0]: expected an IPv4 address or an a.b.c.d/n block");
  EXPECT_NE(message("  max_clients_per_address: 0\n").find("modbus_tcp.max_clients_per_address"), std::string::npos);
  EXPECT_NE(message("  write_client: [127.0.0.1]\n").find("write_client"), std::string::npos);
}

// A raw Modbus TCP client from a chosen source address.
class RawClient {
 public:
  RawClient(const char* source, std::uint16_t port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in src{};
    src.sin_family = AF_INET;
    ::inet_pton(AF_INET, source, &src.sin_addr);
    bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&src), sizeof src) == 0;
    sockaddr_in dst{};
    dst.sin_family = AF_INET;
    dst.sin_port = htons(port);
    ::inet_pton(AF_INET, "127.0.0.1", &dst.sin_addr);
    connected_ = bound_ && ::connect(fd_, reinterpret_cast<sockaddr*>(&dst), sizeof dst) == 0;
  }
  ~RawClient() { ::close(fd_); }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;
  bool connected() const { return connected_; }

  // Sends one PDU, returns the reply PDU (empty: closed or no reply within 1 s).
  std::vector<std::uint8_t> request(const std::vector<std::uint8_t>& pdu) {
    std::vector<std::uint8_t> adu{static_cast<std::uint8_t>(tid_ >> 8), static_cast<std::uint8_t>(tid_), 0, 0,
                                  static_cast<std::uint8_t>((pdu.size() + 1) >> 8),
                                  static_cast<std::uint8_t>(pdu.size() + 1), 1};
    ++tid_;
    adu.insert(adu.end(), pdu.begin(), pdu.end());
    if (::send(fd_, adu.data(), adu.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(adu.size())) return {};
    std::vector<std::uint8_t> in;
    std::uint8_t buf[300];
    while (in.size() < 7 || in.size() < 6u + ((in[4] << 8) | in[5])) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 1000) != 1) return {};
      const ssize_t got = ::recv(fd_, buf, sizeof buf, 0);
      if (got <= 0) return {};
      in.insert(in.end(), buf, buf + got);
    }
    return {in.begin() + 7, in.end()};
  }
  // True when the server closed the connection (within 1 s).
  bool closed_by_server() {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 1000) != 1) return false;
    std::uint8_t b;
    return ::recv(fd_, &b, 1, 0) == 0;
  }

 private:
  int fd_ = -1;
  bool bound_ = false, connected_ = false;
  std::uint16_t tid_ = 1;
};

std::vector<std::uint8_t> fc06(std::uint16_t address, std::uint16_t value) {
  return {0x06, static_cast<std::uint8_t>(address >> 8), static_cast<std::uint8_t>(address),
          static_cast<std::uint8_t>(value >> 8), static_cast<std::uint8_t>(value)};
}
std::vector<std::uint8_t> fc16(std::uint16_t address, const std::vector<std::uint16_t>& v) {
  std::vector<std::uint8_t> p{0x10, static_cast<std::uint8_t>(address >> 8), static_cast<std::uint8_t>(address), 0,
                              static_cast<std::uint8_t>(v.size()), static_cast<std::uint8_t>(2 * v.size())};
  for (auto w : v) {
    p.push_back(static_cast<std::uint8_t>(w >> 8));
    p.push_back(static_cast<std::uint8_t>(w));
  }
  return p;
}
std::vector<std::uint8_t> fc04(std::uint16_t address, std::uint16_t count) {
  return {0x04, static_cast<std::uint8_t>(address >> 8), static_cast<std::uint8_t>(address),
          static_cast<std::uint8_t>(count >> 8), static_cast<std::uint8_t>(count)};
}

std::shared_ptr<const plc::RegisterMap> product_map() {
  static auto map = plc::load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return map;
}

class TcpAccessTest : public ::testing::Test {
 protected:
  void start(TcpServerConfig cfg) {
    static const std::map<std::string, std::uint16_t> ports{
        {"WritesFromUnlistedAddressesAreRefusedAndChangeNothing", 15600},
        {"ReadClientsListsWhoMayReadAtAll", 15601},
        {"OneAddressCannotTakeEverySlot", 15602},
        {"RefusalsArePublishedInTheDiagnosticRegisters", 15603}};
    cfg.bind = "127.0.0.1";
    cfg.port = ports.at(::testing::UnitTest::GetInstance()->current_test_info()->name());
    cfg.idle_timeout_s = 5;
    server = std::make_unique<TcpServer>(image, cfg);
    server->start();
  }
  std::uint16_t reg(std::string_view name) const { return product_map()->find(name)->address; }
  std::uint16_t input_word(std::string_view name) const { return image.input()->words()[reg(name)]; }
  plc::RegisterImage image{product_map()};
  std::unique_ptr<TcpServer> server;
};

const std::vector<std::uint8_t> kIllegalFunction06{0x86, 0x01};
const std::vector<std::uint8_t> kIllegalFunction16{0x90, 0x01};

TEST_F(TcpAccessTest, WritesFromUnlistedAddressesAreRefusedAndChangeNothing) {
  TcpServerConfig cfg;
  cfg.access.write_clients = ClientList::parse({"127.0.0.1", "127.0.1.0/24"});
  start(cfg);
  RawClient plc("127.0.0.1", server->port()), block("127.0.1.77", server->port()), laptop("127.0.0.2", server->port());
  ASSERT_TRUE(plc.connected() && block.connected() && laptop.connected());

  const auto before = image.holding()->words();
  const std::vector<std::uint16_t> holding_before(before.begin(), before.end());
  // The laptop: FC06 to the heartbeat, FC16 to command/seq/param and gripper_height: exception 01 each.
  EXPECT_EQ(laptop.request(fc06(reg(n::plc_heartbeat), 99)), kIllegalFunction06);
  EXPECT_EQ(laptop.request(fc16(reg(n::command), {1, 7, 0, 0})), kIllegalFunction16);
  EXPECT_EQ(laptop.request(fc16(reg(n::gripper_height), {0x0000, 0x1234})), kIllegalFunction16);
  // Even a malformed write is refused the same way, without being parsed.
  EXPECT_EQ(laptop.request({0x10, 0x00}), kIllegalFunction16);
  const auto after = image.holding()->words();
  EXPECT_TRUE(std::equal(after.begin(), after.end(), holding_before.begin()));
  // It still reads, and its connection stays up.
  const auto r = laptop.request(fc04(0, 3));
  ASSERT_EQ(r.size(), 8u);
  EXPECT_EQ(r[0], 0x04);

  // The listed host and a host in the listed block write.
  EXPECT_EQ(plc.request(fc06(reg(n::plc_heartbeat), 99)), fc06(reg(n::plc_heartbeat), 99));
  EXPECT_EQ(image.holding()->words()[reg(n::plc_heartbeat)], 99);
  EXPECT_EQ(block.request(fc06(reg(n::plc_heartbeat), 100)), fc06(reg(n::plc_heartbeat), 100));
  EXPECT_EQ(image.holding()->words()[reg(n::plc_heartbeat)], 100);

  // The server counts an accepted write after its reply; one more round trip
  // on its single thread orders the count before this read of the stats.
  ASSERT_EQ(block.request(fc04(0, 1)).size(), 4u);
  const ServerStats s = server->stats();
  EXPECT_EQ(s.writes_refused, 4u);
  EXPECT_EQ(s.writes, 2u);

  // libmodbus' own client from 127.0.0.1 sees the same server as before.
  Client c = Client::tcp("127.0.0.1", server->port());
  c.set_response_timeout(1.0);
  ASSERT_TRUE(c.connect().ok());
  EXPECT_TRUE(c.write_register(reg(n::plc_heartbeat), 101).ok());
}

TEST_F(TcpAccessTest, ReadClientsListsWhoMayReadAtAll) {
  TcpServerConfig cfg;
  cfg.access.write_clients = ClientList::parse({"127.0.0.1"});
  cfg.access.read_clients = ClientList::parse({"127.0.0.3"});
  start(cfg);
  RawClient plc("127.0.0.1", server->port()), historian("127.0.0.3", server->port()),
      stranger("127.0.0.4", server->port());
  ASSERT_TRUE(plc.connected() && historian.connected());
  EXPECT_EQ(plc.request(fc04(0, 1)).size(), 4u);
  EXPECT_EQ(historian.request(fc04(0, 1)).size(), 4u);
  EXPECT_EQ(historian.request({0x03, 0, 0, 0, 1}).size(), 4u);
  EXPECT_EQ(historian.request(fc06(reg(n::plc_heartbeat), 5)), kIllegalFunction06);
  // A host that may do neither is closed as it connects, and counted.
  EXPECT_TRUE(stranger.closed_by_server());
  const ServerStats s = server->stats();
  EXPECT_EQ(s.refused, 1u);
  EXPECT_EQ(s.writes_refused, 1u);
}

TEST_F(TcpAccessTest, OneAddressCannotTakeEverySlot) {
  TcpServerConfig cfg;
  cfg.max_clients = 4;
  cfg.max_clients_per_address = 2;
  start(cfg);
  std::vector<std::unique_ptr<RawClient>> hmi;
  for (int i = 0; i < 3; ++i) hmi.push_back(std::make_unique<RawClient>("127.0.0.2", server->port()));
  // The first two are served; the third is closed at once.
  EXPECT_EQ(hmi[0]->request(fc04(0, 1)).size(), 4u);
  EXPECT_EQ(hmi[1]->request(fc04(0, 1)).size(), 4u);
  EXPECT_TRUE(hmi[2]->closed_by_server());
  // The PLC still gets in, twice, from its own address.
  RawClient plc1("127.0.0.1", server->port()), plc2("127.0.0.1", server->port());
  EXPECT_EQ(plc1.request(fc04(0, 1)).size(), 4u);
  EXPECT_EQ(plc2.request(fc04(0, 1)).size(), 4u);
  // Now max_clients (4) is reached: a fifth from a fresh address is refused too.
  RawClient other("127.0.0.5", server->port());
  EXPECT_TRUE(other.closed_by_server());
  EXPECT_EQ(server->stats().refused, 2u);
  EXPECT_EQ(server->stats().active, 4u);
}

TEST_F(TcpAccessTest, RefusalsArePublishedInTheDiagnosticRegisters) {
  TcpServerConfig cfg;
  cfg.access.write_clients = ClientList::parse({"127.0.0.1"});
  cfg.access.read_clients = ClientList::parse({"127.0.0.2"});
  cfg.max_clients_per_address = 1;
  start(cfg);
  EXPECT_EQ(input_word(n::modbus_writes_refused), 0);
  {
    RawClient reader("127.0.0.2", server->port());
    for (int i = 0; i < 5; ++i) EXPECT_EQ(reader.request(fc06(reg(n::plc_heartbeat), 1)), kIllegalFunction06);
    RawClient second("127.0.0.2", server->port());  // over max_clients_per_address
    EXPECT_TRUE(second.closed_by_server());
    RawClient stranger("127.0.0.9", server->port());  // neither list
    EXPECT_TRUE(stranger.closed_by_server());
  }
  // Published by the server thread within its 100 ms wake-up.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (input_word(n::modbus_connections_refused) != 2 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(input_word(n::modbus_writes_refused), 5);
  EXPECT_EQ(input_word(n::modbus_connections_refused), 2);
  // And a PLC reads them with FC04 like any other input register.
  RawClient plc("127.0.0.1", server->port());
  const auto r = plc.request(fc04(reg(n::modbus_writes_refused), 2));
  EXPECT_EQ(r, (std::vector<std::uint8_t>{0x04, 4, 0, 5, 0, 2}));
}

}  // namespace
}  // namespace tdh::drivers::modbus
