#pragma once
// Enters a new user and network namespace whose only interface is its
// loopback, up, with 127.0.0.2 beside 127.0.0.1: the GigE Vision tests and
// benchmark run their cameras there, so no GVCP / GVSP packet (nor a
// discovery broadcast) leaves it, and parallel runs cannot meet. Call it
// first in main(), before any thread exists (unshare(CLONE_NEWUSER) refuses
// a threaded process). false with the reason when it cannot be made.
#include <string>

namespace tdh::testing {

bool enter_private_network(std::string& why);

}  // namespace tdh::testing
