// BlockMirror: the lock-free word copy the Modbus servers answer reads from.
#include "tdh/plc/block_mirror.hpp"
#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace tdh::plc {
namespace {

TEST(BlockMirror, ReadsTheLatestPublishAndRefusesRangesOutsideTheBlock) {
  BlockMirror m(5);
  std::vector<std::uint16_t> out(5, 0xAAAA);
  ASSERT_TRUE(m.read(0, out));
  EXPECT_EQ(out, std::vector<std::uint16_t>(5, 0));  // nothing published yet: zeros
  const std::vector<std::uint16_t> a{1, 2, 3, 4, 5}, b{10, 20, 30, 40, 50};
  m.publish(a);
  m.publish(b);
  std::vector<std::uint16_t> two(2);
  ASSERT_TRUE(m.read(3, two));
  EXPECT_EQ(two, (std::vector<std::uint16_t>{40, 50}));
  std::vector<std::uint16_t> past(3, 7);
  EXPECT_FALSE(m.read(3, past));
  EXPECT_EQ(past, (std::vector<std::uint16_t>{7, 7, 7}));  // untouched
}

// A writer publishing flat out (publish g fills every word pair with the
// 32-bit g) laps the ring many times during the readers' copies: every copy
// must still come from one publish, and a reader never goes back to an older one.
TEST(BlockMirror, CopiesUnderAFlatOutWriterAreNeverTornNorOlderThanTheLastOne) {
  constexpr std::size_t kWords = 44;
  constexpr long kReads = 100000;
  BlockMirror m(kWords);
  std::atomic<bool> done{false};
  std::atomic<long> torn{0}, backwards{0}, reads{0};
  std::vector<std::thread> readers;
  for (int k = 0; k < 2; ++k) {
    readers.emplace_back([&] {
      std::vector<std::uint16_t> w(kWords);
      std::uint32_t last = 0;
      while (!done) {
        ASSERT_TRUE(m.read(0, w));
        ++reads;
        for (std::size_t i = 2; i < kWords; i += 2) {
          if (w[i] != w[0] || w[i + 1] != w[1]) ++torn;
        }
        const std::uint32_t g = (std::uint32_t{w[0]} << 16) | w[1];
        if (g < last) ++backwards;
        last = g;
      }
    });
  }
  std::vector<std::uint16_t> words(kWords);
  std::uint32_t g = 0;
  // Until the readers made enough copies (bounded, for a starved machine).
  while ((reads < kReads || g < 100000) && g < 50'000'000) {
    ++g;
    for (std::size_t i = 0; i < kWords; i += 2) {
      words[i] = static_cast<std::uint16_t>(g >> 16);
      words[i + 1] = static_cast<std::uint16_t>(g & 0xFFFF);
    }
    m.publish(words);
  }
  done = true;
  for (auto& t : readers) t.join();
  EXPECT_GT(reads.load(), 1000);
  EXPECT_GE(g, 100000u);
  EXPECT_EQ(torn.load(), 0);
  EXPECT_EQ(backwards.load(), 0);
  std::vector<std::uint16_t> last(2);
  ASSERT_TRUE(m.read(kWords - 2, last));
  EXPECT_EQ((std::uint32_t{last[0]} << 16) | last[1], g);
}

// The image keeps its mirror in step with every swap of either block.
TEST(BlockMirror, RegisterImageReadWordsFollowsEverySwap) {
  auto map = load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  RegisterImage image(map);
  auto words_equal_snapshot = [&](Block b) {
    auto snap = image.snapshot(b);
    std::vector<std::uint16_t> w(snap->words().size());
    EXPECT_TRUE(image.read_words(b, 0, w));
    return std::equal(w.begin(), w.end(), snap->words().begin());
  };
  EXPECT_TRUE(words_equal_snapshot(Block::input));
  EXPECT_TRUE(words_equal_snapshot(Block::holding));
  image.update_input([](InputUpdate& u) { u.set(names::grab_x, -1.2345); });
  EXPECT_TRUE(words_equal_snapshot(Block::input));
  std::vector<std::uint16_t> gx(2);
  ASSERT_TRUE(image.read_words(Block::input, static_cast<std::uint16_t>(map->find(names::grab_x)->address), gx));
  EXPECT_EQ(gx, (std::vector<std::uint16_t>{0xFFFF, 0xCFC7}));  // -12345, high word first
  ASSERT_TRUE(image.write_holding_value(names::gripper_height, -0.25, 1).ok());
  EXPECT_TRUE(words_equal_snapshot(Block::holding));
  const std::uint16_t hb[] = {42};
  ASSERT_TRUE(image.write_holding(static_cast<std::uint16_t>(map->find(names::plc_heartbeat)->address), hb, 2).ok());
  EXPECT_TRUE(words_equal_snapshot(Block::holding));
  std::vector<std::uint16_t> past(2);
  EXPECT_FALSE(image.read_words(Block::input, static_cast<std::uint16_t>(map->input_size() - 1), past));
}

}  // namespace
}  // namespace tdh::plc
