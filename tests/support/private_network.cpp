#include "private_network.hpp"

#include <sched.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>

namespace tdh::testing {

namespace {

bool write_file(const char* path, const std::string& text, std::string& why) {
  std::ofstream f(path);
  f << text;
  f.close();
  if (!f) why = std::string("cannot write ") + path;
  return static_cast<bool>(f);
}

}  // namespace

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

}  // namespace tdh::testing
