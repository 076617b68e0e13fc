#include "tdh/service/sd_notify.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>

namespace tdh::service {
namespace {

// A datagram socket standing in for systemd's notify socket.
struct FakeSystemd {
  int fd = -1;
  std::string path;
  explicit FakeSystemd(bool abstract) {
    fd = ::socket(AF_UNIX, SOCK_DGRAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    const std::string name = "tdh-notify-test-" + std::to_string(::getpid()) + (abstract ? "-a" : "-p");
    socklen_t len;
    if (abstract) {
      path = "@" + name;
      std::memcpy(a.sun_path + 1, name.data(), name.size());
      len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size());
    } else {
      path = "/tmp/" + name;
      ::unlink(path.c_str());
      std::memcpy(a.sun_path, path.data(), path.size());
      len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + path.size() + 1);
    }
    EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), len), 0) << std::strerror(errno);
    timeval tv{1, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~FakeSystemd() {
    ::close(fd);
    if (path[0] == '/') ::unlink(path.c_str());
  }
  std::string receive() const {
    char buf[256];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
  }
};

TEST(Notifier, SendsReadyAndWatchdogToAPathSocket) {
  FakeSystemd sd(false);
  Notifier n(sd.path);
  ASSERT_TRUE(n.enabled());
  EXPECT_TRUE(n.ready());
  EXPECT_EQ(sd.receive(), "READY=1");
  EXPECT_TRUE(n.watchdog());
  EXPECT_EQ(sd.receive(), "WATCHDOG=1");
  EXPECT_TRUE(n.status("calibrated, 30 Hz"));
  EXPECT_EQ(sd.receive(), "STATUS=calibrated, 30 Hz");
}

TEST(Notifier, SendsToAnAbstractSocket) {
  FakeSystemd sd(true);
  Notifier n(sd.path);
  EXPECT_TRUE(n.stopping());
  EXPECT_EQ(sd.receive(), "STOPPING=1");
}

TEST(Notifier, ReadsTheEnvironmentAndIsANoOpWithoutIt) {
  ::unsetenv("NOTIFY_SOCKET");
  Notifier off = Notifier::from_environment();
  EXPECT_FALSE(off.enabled());
  EXPECT_FALSE(off.ready());
  ::setenv("NOTIFY_SOCKET", "/run/systemd/notify", 1);
  ::setenv("WATCHDOG_USEC", "3000000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  Notifier on = Notifier::from_environment();
  EXPECT_TRUE(on.enabled());
  ASSERT_TRUE(on.watchdog_interval());
  EXPECT_EQ(on.watchdog_interval()->count(), 3000000);
  ::setenv("WATCHDOG_PID", "1", 1);  // the watchdog is meant for another process
  EXPECT_FALSE(Notifier::from_environment().watchdog_interval());
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  ::unsetenv("WATCHDOG_PID");
}

}  // namespace
}  // namespace tdh::service
