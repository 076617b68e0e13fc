// The web server's connection handling against raw sockets on 127.0.0.1:
// what a browser gets, and what a broken or hostile client gets (status and
// counter), while a well-behaved client is still served.
#include "tdh/drivers/http/server.hpp"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace tdh::drivers::http {
namespace {

using Clock = std::chrono::steady_clock;

class Conn {
 public:
  explicit Conn(int port, int rcvbuf = 0) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (rcvbuf > 0) ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~Conn() { ::close(fd_); }
  bool ok() const { return ok_; }
  void send(const std::string& s) { ASSERT_EQ(::send(fd_, s.data(), s.size(), MSG_NOSIGNAL), static_cast<ssize_t>(s.size())); }
  // For a client still sending when the server may already have answered and
  // closed: false once the connection is gone.
  bool try_send(const std::string& s) { return ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(s.size()); }
  // Everything until the peer closes or `timeout_s` passes.
  std::string read_all(double timeout_s) {
    std::string out;
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    char buf[65536];
    while (Clock::now() < until) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }
  // One response whose body has Content-Length (keep-alive).
  std::string read_response(double timeout_s) {
    std::string out;
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    char buf[4096];
    while (Clock::now() < until) {
      const auto he = out.find("\r\n\r\n");
      if (he != std::string::npos) {
        const auto cl = out.find("Content-Length: ");
        if (cl != std::string::npos && cl < he) {
          const std::size_t len = std::stoul(out.substr(cl + 16));
          if (out.size() >= he + 4 + len) return out;
        }
      }
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    return out;
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

std::string status_line(const std::string& r) { return r.substr(0, r.find("\r\n")); }

// A counter the server's thread updates once the response is on its way
// (the logger runs after the write): its value within a second.
template <class F>
auto settled(F read, decltype(read()) want) {
  const auto until = Clock::now() + std::chrono::seconds(1);
  auto v = read();
  while (v != want && Clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    v = read();
  }
  return v;
}

class HttpServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    HttpServerConfig c;
    c.bind = "127.0.0.1";
    c.port = 0;
    c.max_clients = 3;
    c.max_header_bytes = 4096;
    c.header_timeout_s = 0.5;
    c.write_timeout_s = 0.4;
    c.keep_alive_s = 2.0;
    server_ = std::make_unique<HttpServer>(c);
    server_->get("/hello", [](const HttpRequest& r, HttpResponse& o) { o.body = "hi " + r.param("who"); });
    server_->get("/big", [](const HttpRequest&, HttpResponse& o) { o.body.assign(16 << 20, 'x'); });
    // A body sent from shared buffers (as a frame's JPEG is): the answer
    // keeps them alive after the handler has returned.
    server_->get("/parts", [](const HttpRequest&, HttpResponse& o) {
      std::string big(100000, 'j');
      for (std::size_t i = 0; i < big.size(); i += 997) big[i] = static_cast<char>('a' + (i / 997) % 26);
      o.content_type = "image/jpeg";
      o.body = "head-";
      o.shared = {std::make_shared<const std::string>(std::move(big)), nullptr,
                  std::make_shared<const std::string>("-tail")};
    });
    server_->get("/emptyshared", [](const HttpRequest&, HttpResponse& o) {
      o.shared = {std::make_shared<const std::string>(), nullptr};
    });
    server_->get("/bigshared", [](const HttpRequest&, HttpResponse& o) {
      o.shared = {std::make_shared<const std::string>(16 << 20, 's')};
    });
    server_->start();
    port_ = server_->port();
    ASSERT_GT(port_, 0);
  }
  std::unique_ptr<HttpServer> server_;
  int port_ = 0;
};

TEST_F(HttpServerTest, ServesARouteWithItsQueryAndKeepsTheConnection) {
  Conn c(port_);
  ASSERT_TRUE(c.ok());
  c.send("GET /hello?who=driller HTTP/1.1\r\nHost: x\r\n\r\n");
  const std::string r1 = c.read_response(2.0);
  EXPECT_EQ(status_line(r1), "HTTP/1.1 200 OK");
  EXPECT_NE(r1.find("\r\n\r\nhi driller"), std::string::npos) << r1;
  c.send("GET /hello?who=again HTTP/1.1\r\nHost: x\r\n\r\n");  // same connection
  const std::string r2 = c.read_response(2.0);
  EXPECT_NE(r2.find("hi again"), std::string::npos) << r2;
  EXPECT_EQ(settled([&] { return server_->counters().requests.load(); }, 2u), 2u);
  EXPECT_EQ(server_->counters().connections.load(), 1u);
}

// A browser asks for brotli or gzip; the box answers plain (compressing a
// few kB of JSON for a local network cost half its CPU with four pages
// open), and the header does not confuse the next request on the connection.
TEST_F(HttpServerTest, ABrowsersCompressedEncodingsAreAnsweredPlain) {
  server_->stop();
  server_ = std::make_unique<HttpServer>(server_->config());
  const std::string json(4000, 'a');
  server_->get("/json", [&](const HttpRequest&, HttpResponse& o) {
    o.content_type = "application/json";
    o.body = "\"" + json + "\"";
  });
  server_->start();
  Conn c(server_->port());
  ASSERT_TRUE(c.ok());
  for (const char* enc : {"Accept-Encoding: gzip, deflate, br\r\n", "accept-encoding: br\r\n", "ACCEPT-ENCODING:gzip\r\n"}) {
    c.send(std::string("GET /json HTTP/1.1\r\nHost: x\r\n") + enc + "Accept: */*\r\n\r\n");
    const std::string r = c.read_response(2.0);
    EXPECT_EQ(status_line(r), "HTTP/1.1 200 OK") << enc;
    EXPECT_EQ(r.find("Content-Encoding"), std::string::npos) << enc << r.substr(0, 300);
    EXPECT_NE(r.find("\r\n\r\n\"" + json + "\""), std::string::npos) << enc;
  }
}

// The handlers run below the process' priority (web.thread_nice), so the
// loop's thread gets the CPU first on a busy box.
TEST_F(HttpServerTest, HandlersRunAtTheConfiguredNiceValue) {
  server_->stop();
  HttpServerConfig c = server_->config();
  c.thread_nice = 7;
  server_ = std::make_unique<HttpServer>(c);
  server_->get("/nice", [](const HttpRequest&, HttpResponse& o) {
    o.body = std::to_string(::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid())));
  });
  server_->start();
  Conn conn(server_->port());
  conn.send("GET /nice HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string r = conn.read_all(2.0);
  // Relative to the process (its main thread), which a test runner may have niced itself.
  const int want = std::min(19, ::getpriority(PRIO_PROCESS, static_cast<id_t>(::getpid())) + 7);
  EXPECT_NE(r.find("\r\n\r\n" + std::to_string(want)), std::string::npos) << r;
}

TEST_F(HttpServerTest, HandlersRunInTheIdleSchedulingClassWhenAsked) {
  for (const bool idle : {true, false}) {
    server_->stop();
    HttpServerConfig c = server_->config();
    c.thread_idle = idle;
    server_ = std::make_unique<HttpServer>(c);
    server_->get("/class", [](const HttpRequest&, HttpResponse& o) {
      o.body = "class " + std::to_string(::sched_getscheduler(0));
    });
    server_->start();
    Conn conn(server_->port());
    conn.send("GET /class HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    const std::string r = conn.read_all(2.0);
    EXPECT_NE(r.find("class " + std::to_string(idle ? SCHED_IDLE : SCHED_OTHER)), std::string::npos) << idle << r;
  }
}

TEST_F(HttpServerTest, UnknownPathIs404AndCounted) {
  Conn c(port_);
  c.send("GET /cgi-bin/robot HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(status_line(c.read_all(2.0)), "HTTP/1.1 404 Not Found");
  EXPECT_EQ(server_->counters().not_found.load(), 1u);
}

TEST_F(HttpServerTest, AnyMethodButGetIs405) {
  for (const char* m : {"POST", "PUT", "DELETE"}) {
    Conn c(port_);
    c.send(std::string(m) + " /hello HTTP/1.1\r\nHost: x\r\nContent-Length: 4\r\n\r\nstop");
    const std::string r = c.read_all(2.0);
    EXPECT_EQ(status_line(r), "HTTP/1.1 405 Method Not Allowed") << m;
    EXPECT_NE(r.find("Allow: GET, HEAD"), std::string::npos);
  }
  EXPECT_EQ(server_->counters().method_not_allowed.load(), 3u);
}

TEST_F(HttpServerTest, OversizedHeadIs431) {
  Conn c(port_);
  c.send("GET /hello HTTP/1.1\r\nHost: x\r\nX-Junk: " + std::string(6000, 'a') + "\r\n\r\n");
  EXPECT_EQ(status_line(c.read_all(2.0)), "HTTP/1.1 431 Request Header Fields Too Large");
  // A head that never ends is cut at the limit too, not buffered on.
  Conn d(port_);
  d.send("GET /hello HTTP/1.1\r\n");
  // The server cuts the head at the limit and may close before the last
  // lines are sent (a loaded machine once saw the send fail): stop then.
  for (int i = 0; i < 100; ++i)
    if (!d.try_send("X-More: " + std::string(100, 'b') + "\r\n")) break;
  EXPECT_EQ(status_line(d.read_all(2.0)), "HTTP/1.1 431 Request Header Fields Too Large");
  EXPECT_EQ(server_->counters().header_too_large.load(), 2u);
}

TEST_F(HttpServerTest, HeadNotCompleteInTimeIs408) {
  Conn c(port_);
  const auto t0 = Clock::now();
  c.send("GET /hello HTTP/1.1\r\nHost: x\r\n");  // never the blank line
  const std::string r = c.read_all(3.0);
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_EQ(status_line(r), "HTTP/1.1 408 Request Timeout");
  EXPECT_GT(dt, 0.4);
  EXPECT_LT(dt, 2.0);
  EXPECT_EQ(server_->counters().header_timeout.load(), 1u);
}

TEST_F(HttpServerTest, ConnectionsBeyondTheLimitGet503AtOnce) {
  std::vector<std::unique_ptr<Conn>> silent;
  for (int i = 0; i < 3; ++i) silent.push_back(std::make_unique<Conn>(port_));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // all three accepted
  Conn extra(port_);
  const auto t0 = Clock::now();
  const std::string r = extra.read_all(1.0);
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_EQ(status_line(r), "HTTP/1.1 503 Service Unavailable");
  EXPECT_LT(dt, 0.3);  // written by the accepting thread, not after a slot frees
  EXPECT_EQ(server_->counters().busy.load(), 1u);
  // The silent ones time out (408) and free their slots; a browser is served again.
  for (auto& s : silent) EXPECT_EQ(status_line(s->read_all(2.0)), "HTTP/1.1 408 Request Timeout");
  Conn later(port_);
  later.send("GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(status_line(later.read_all(2.0)), "HTTP/1.1 200 OK");
}

TEST_F(HttpServerTest, ABurstOfConnectionsIsQueuedByTheKernelNotDroppedIntoSynRetries) {
  // httplib listens with a backlog of 5: a burst of more connections than
  // that waited in SYN retries (1 s, 3 s), and the web test's 40 at once saw
  // 3 of its 8 extra connections refused instead of 8 (the silent ones'
  // header timeouts freed slots meanwhile). The server listens again with
  // room for four times max_clients; the kernel's own figure is read back.
  EXPECT_EQ(server_->listen_backlog(), 4 * 3 + 16);
  // ...and 30 connections made at once are all connected and answered (503
  // beyond the 3 slots) within two seconds, less than a second SYN retry
  // and the 0.5 s header timeout that would free a slot.
  const auto t0 = Clock::now();
  std::vector<std::unique_ptr<Conn>> burst;
  for (int i = 0; i < 30; ++i) burst.push_back(std::make_unique<Conn>(port_));
  int refused = 0;
  for (auto& c : burst) {
    const double left = 2.0 - std::chrono::duration<double>(Clock::now() - t0).count();
    if (left > 0.0 && status_line(c->read_all(std::min(left, 0.05))) == "HTTP/1.1 503 Service Unavailable") ++refused;
  }
  EXPECT_GE(refused, 27 - 2);  // all but the 3 served (two more may have found a slot freed meanwhile)
}

TEST_F(HttpServerTest, ClientThatDoesNotReadIsDroppedAndOthersAreServed) {
  Conn slow(port_, 4096);
  slow.send("GET /big HTTP/1.1\r\nHost: x\r\n\r\n");
  const auto t0 = Clock::now();
  while (server_->counters().slow_client.load() == 0 && Clock::now() - t0 < std::chrono::seconds(5)) {
    Conn other(port_);
    other.send("GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    const std::string st = status_line(other.read_all(1.0));
    EXPECT_EQ(st, "HTTP/1.1 200 OK");
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_EQ(server_->counters().slow_client.load(), 1u);
  EXPECT_LT(dt, 3.0);
  EXPECT_EQ(settled([&] { return server_->counters().active.load(); }, 0), 0);
}

std::string parts_body() {
  std::string big(100000, 'j');
  for (std::size_t i = 0; i < big.size(); i += 997) big[i] = static_cast<char>('a' + (i / 997) % 26);
  return "head-" + big + "-tail";
}

TEST_F(HttpServerTest, SharedPartsAreSentWholeInOrderWithTheirLength) {
  Conn c(port_);
  ASSERT_TRUE(c.ok());
  for (int i = 0; i < 2; ++i) {  // twice on one keep-alive connection
    c.send("GET /parts HTTP/1.1\r\nHost: x\r\n\r\n");
    const std::string r = c.read_response(2.0);
    ASSERT_EQ(status_line(r), "HTTP/1.1 200 OK");
    const std::string want = parts_body();
    EXPECT_NE(r.find("Content-Length: " + std::to_string(want.size()) + "\r\n"), std::string::npos);
    EXPECT_NE(r.find("Content-Type: image/jpeg"), std::string::npos);
    const auto he = r.find("\r\n\r\n");
    ASSERT_NE(he, std::string::npos);
    EXPECT_TRUE(r.compare(he + 4, std::string::npos, want) == 0) << "body of " << r.size() - he - 4 << " bytes differs";
  }
  c.send("GET /emptyshared HTTP/1.1\r\nHost: x\r\n\r\n");
  const std::string e = c.read_response(2.0);
  EXPECT_EQ(status_line(e), "HTTP/1.1 200 OK");
  EXPECT_NE(e.find("Content-Length: 0\r\n"), std::string::npos) << e;
  c.send("HEAD /parts HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string h = c.read_all(1.0);
  EXPECT_EQ(status_line(h), "HTTP/1.1 200 OK");
  EXPECT_EQ(h.size(), h.find("\r\n\r\n") + 4) << "a HEAD answer has no body";
}

TEST_F(HttpServerTest, ClientThatDoesNotReadASharedBodyIsDropped) {
  Conn slow(port_, 4096);
  slow.send("GET /bigshared HTTP/1.1\r\nHost: x\r\n\r\n");
  const auto t0 = Clock::now();
  while (server_->counters().slow_client.load() == 0 && Clock::now() - t0 < std::chrono::seconds(5))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(server_->counters().slow_client.load(), 1u);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 3.0);
  EXPECT_EQ(settled([&] { return server_->counters().active.load(); }, 0), 0);
}

TEST_F(HttpServerTest, StopEndsSilentConnectionsPromptly) {
  Conn silent(port_);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const auto t0 = Clock::now();
  server_->stop();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 1.0);
}

TEST(HttpServerBind, PortInUseNamesTheAddress) {
  HttpServerConfig c;
  c.bind = "127.0.0.1";
  c.port = 0;
  HttpServer a(c);
  a.start();
  c.port = a.port();
  HttpServer b(c);
  try {
    b.start();
    FAIL() << "second bind succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(c.port)), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tdh::drivers::http
