// The GigE tests' main: before gtest (and before any thread) the process
// enters a network namespace of its own (tests/support/private_network.hpp).
// A process that cannot make it fails and says why: it never falls back to
// the host's network.
#include "private_network.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>

int main(int argc, char** argv) {
  bool listing = false;
  for (int i = 1; i < argc; ++i) listing = listing || std::strncmp(argv[i], "--gtest_list_tests", 18) == 0;
  if (!listing) {
    std::string why;
    if (!tdh::testing::enter_private_network(why)) {
      std::fprintf(stderr, "FAILED: the GigE Vision tests run only in a network namespace of their own, "
                           "and it cannot be made: %s\n", why.c_str());
      return 1;
    }
  }
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
