// The GigE tests' main: before gtest (and before any thread) the process
// enters a new user and network namespace with only its loopback, brought up
// with 127.0.0.2 beside 127.0.0.1, so both fake cameras and the driver talk
// over a loopback no other process shares. A process that cannot make the
// namespace fails and says why: it never falls back to the host's network.
#include <gtest/gtest.h>

#include <sched.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

namespace {

bool write_file(const char* path, const std::string& text, std::string& why) {
  std::ofstream f(path);
  f << text;
  f.close();
  if (!f) why = std::string("cannot write ") + path;
  return static_cast<bool>(f);
}

bool enter_private_network(std::string& why) {
  const uid_t uid = getuid();
  const gid_t gid = getgid();
  if (unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0) {
    why = std::string("unshare(CLONE_NEWUSER | CLONE_NEWNET): ") + std::strerror(errno);
    return false;
  }
  if (!write_file("/proc/self/setgroups", "deny", why) ||
      !write_file("/proc/self/uid_map", "0 " + std::to_string(uid) + " 1", why) ||
      !write_file("/proc/self/gid_map", "0 " + std::to_string(gid) + " 1", why)) {
    return false;
  }
  const int rc = std::system("ip link set lo up && ip addr add 127.0.0.2/8 dev lo");
  if (rc != 0) {
    why = "ip link set lo up / ip addr add 127.0.0.2/8 dev lo failed (exit " + std::to_string(rc) + ")";
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  bool listing = false;
  for (int i = 1; i < argc; ++i) listing = listing || std::strncmp(argv[i], "--gtest_list_tests", 18) == 0;
  if (!listing) {
    std::string why;
    if (!enter_private_network(why)) {
      std::fprintf(stderr, "FAILED: the GigE Vision tests run only in a network namespace of their own, "
                           "and it cannot be made: %s\n", why.c_str());
      return 1;
    }
  }
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
