#include "tdh/drivers/modbus/repeat_limit.hpp"

#include <gtest/gtest.h>

namespace tdh::drivers::modbus {
namespace {

// Line noise giving 7 bad frames a second for a minute: one line per 10 s,
// each telling how many it stands for, instead of 420 lines.
TEST(RepeatLimit, NoiseAtSevenPerSecondGivesOneLinePerInterval) {
  RepeatLimit limit(10.0);
  int lines = 0;
  std::uint64_t total = 0;
  for (int i = 0; i < 420; ++i) {
    std::uint64_t suppressed = 0;
    if (limit.allow(100.0 + i / 7.0, suppressed)) {
      ++lines;
      total += 1 + suppressed;
    }
  }
  EXPECT_EQ(lines, 6);
  std::uint64_t last = 0;
  EXPECT_TRUE(limit.allow(200.0, last));
  EXPECT_EQ(total + last, 420u);  // every occurrence is accounted for
}

TEST(RepeatLimit, TheFirstOccurrenceIsLoggedAtOnce) {
  RepeatLimit limit(10.0);
  std::uint64_t suppressed = 99;
  EXPECT_TRUE(limit.allow(0.0, suppressed));
  EXPECT_EQ(suppressed, 0u);
  EXPECT_FALSE(limit.allow(9.9, suppressed));
  EXPECT_TRUE(limit.allow(10.0, suppressed));
  EXPECT_EQ(suppressed, 1u);
}

}  // namespace
}  // namespace tdh::drivers::modbus
