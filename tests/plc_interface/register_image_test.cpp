#include "tdh/plc/names.hpp"
#include "tdh/plc/register_image.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

namespace tdh::plc {
namespace {

std::shared_ptr<const RegisterMap> product_map() {
  static auto map = load_register_map(std::string(TDH_SOURCE_DIR) + "/config/register_map.yaml");
  return map;
}

TEST(RegisterImage, StartsWithInvalidCodesAndInitialValues) {
  RegisterImage img(product_map());
  auto in = img.input();
  EXPECT_EQ(in->get(names::grab_x).status, CodecStatus::invalid_code);
  EXPECT_EQ(in->get(names::map_version).value, 2.0);
  EXPECT_EQ(in->get(names::cmd_state).value, 0.0);
  EXPECT_EQ(img.holding()->get(names::gripper_height).status, CodecStatus::invalid_code);
  EXPECT_EQ(img.holding()->get(names::plc_heartbeat).value, 0.0);
}

TEST(RegisterImage, UpdateSwapsANewSnapshotAndOldReadersKeepTheirs) {
  RegisterImage img(product_map());
  auto before = img.input();
  img.update_input([](InputUpdate& u) {
    EXPECT_EQ(u.set(names::grab_x, 1.25), CodecStatus::ok);
    EXPECT_TRUE(u.set_bit(names::status, names::bit_online, true));
  });
  auto after = img.input();
  EXPECT_NE(before.get(), after.get());
  EXPECT_EQ(after->generation(), before->generation() + 1);
  EXPECT_DOUBLE_EQ(after->get(names::grab_x).value, 1.25);
  EXPECT_TRUE(after->bit(names::status, names::bit_online));
  EXPECT_EQ(before->get(names::grab_x).status, CodecStatus::invalid_code);  // immutable
  EXPECT_FALSE(before->bit(names::status, names::bit_online));
}

TEST(RegisterImage, OutOfRangePublishIsFlaggedInvalid) {
  RegisterImage img(product_map());
  img.update_input([](InputUpdate& u) { EXPECT_EQ(u.set(names::grab_y, 42.0), CodecStatus::out_of_range); });
  auto w = img.input()->words_of(*product_map()->find(names::grab_y));
  EXPECT_EQ(w[0], 0x8000);
  EXPECT_EQ(w[1], 0x0000);
}

// A reader never sees grab_x and grab_y from different results, nor a torn
// 32-bit word, while a publisher swaps results as fast as it can.
TEST(RegisterImage, ConcurrentReadersSeeWholeResults) {
  RegisterImage img(product_map());
  std::atomic<bool> stop{false};
  std::thread publisher([&] {
    for (int i = 0; i < 20000; ++i) {
      // Results alternate between two points whose words all differ.
      const double v = (i % 2) ? 6.5536 : -6.5537;
      img.update_input([&](InputUpdate& u) {
        u.set(names::grab_x, v);
        u.set(names::grab_y, v);
      });
    }
    stop = true;
  });
  std::uint64_t reads = 0, torn = 0;
  while (!stop) {
    auto s = img.input();
    auto x = s->get(names::grab_x), y = s->get(names::grab_y);
    if (x.valid() != y.valid() || (x.valid() && x.value != y.value)) ++torn;
    if (x.valid() && x.value != 6.5536 && x.value != -6.5537) ++torn;
    ++reads;
  }
  publisher.join();
  EXPECT_GT(reads, 0u);
  EXPECT_EQ(torn, 0u);
}

// Two fieldbuses (a Modbus connection and the CAN receiver) write the
// holding block at once while the loop reads it: every accepted write is one
// swap (the generation counts them all, none lost to the other writer), a
// reader's generation never goes back, and the two entries of one write are
// always seen together.
TEST(RegisterImage, ConcurrentHoldingWritersAreEachOneSwapAndReadersSeeWholeWrites) {
  RegisterImage img(product_map());
  const auto g0 = img.holding()->generation();
  constexpr int kWrites = 5000;
  std::atomic<int> done{0};
  std::atomic<bool> reading{false};  // the writers start once the reader reads: on a busy machine
                                     // they could otherwise finish before its first read
  auto writer = [&](double theta1) {
    while (!reading) std::this_thread::yield();
    for (int i = 0; i < kWrites; ++i) {
      // theta1 names the writer, the counter is 1 for one and 2 for the other.
      RegisterImage::NamedValue vals[] = {{names::encoder_theta1, theta1},
                                          {names::encoder_counter, theta1 > 0 ? 1.0 : 2.0}};
      EXPECT_TRUE(img.write_holding_values(vals, i).ok());
    }
    ++done;
  };
  std::thread a(writer, 0.5), b(writer, -0.5);
  std::uint64_t last = 0, reads = 0, backwards = 0, mixed = 0;
  while (done < 2) {
    const auto s = img.holding();
    reading = true;
    if (s->generation() < last) ++backwards;
    last = s->generation();
    const double t1 = s->get(names::encoder_theta1).value, c = s->get(names::encoder_counter).value;
    if (s->generation() > g0 && !((t1 > 0 && c == 1.0) || (t1 < 0 && c == 2.0))) ++mixed;
    ++reads;
  }
  a.join();
  b.join();
  EXPECT_GT(reads, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(mixed, 0u);
  EXPECT_EQ(img.holding()->generation(), g0 + 2 * kWrites);
}

TEST(RegisterImage, HoldingWriteIsValidatedWhole) {
  RegisterImage img(product_map());
  const auto& map = *product_map();
  const std::uint16_t t1 = map.find(names::encoder_theta1)->address;
  // theta1 = 0.5 rad = 500000 = 0x0007A120, d2 = 1.5 m = 150000 = 0x000249F0.
  std::uint16_t ok[4] = {0x0007, 0xA120, 0x0002, 0x49F0};
  WriteResult r = img.write_holding(t1, ok, 123);
  ASSERT_TRUE(r.ok());
  auto h = img.holding();
  EXPECT_DOUBLE_EQ(h->get(names::encoder_theta1).value, 0.5);
  EXPECT_DOUBLE_EQ(h->get(names::encoder_d2).value, 1.5);
  EXPECT_EQ(h->entry_time_ns(*map.id(names::encoder_d2)), 123);

  // theta1 = 7 rad is outside [-6.3, 6.3]: exception 03, nothing applied (d2 neither).
  std::uint16_t bad[4] = {0x006A, 0xCFC0, 0x0000, 0x0001};
  r = img.write_holding(t1, bad, 200);
  EXPECT_EQ(r.status, WriteStatus::illegal_value);
  ASSERT_NE(r.entry, nullptr);
  EXPECT_EQ(r.entry->name, names::encoder_theta1);
  EXPECT_DOUBLE_EQ(img.holding()->get(names::encoder_d2).value, 1.5);

  // Half of a 32-bit entry: exception 02.
  std::uint16_t half[1] = {0};
  EXPECT_EQ(img.write_holding(t1 + 1, half, 1).status, WriteStatus::illegal_address);
  EXPECT_EQ(img.write_holding(t1, half, 1).status, WriteStatus::illegal_address);
  // Beyond the block: 02.
  EXPECT_EQ(img.write_holding(map.holding_size(), half, 1).status, WriteStatus::illegal_address);
  // Undefined command value: 03.
  std::uint16_t cmd[1] = {99};
  EXPECT_EQ(img.write_holding(map.find(names::command)->address, cmd, 1).status, WriteStatus::illegal_value);
}

TEST(RegisterImage, WriteByNameUsesTheSamePathAndNotifies) {
  RegisterImage img(product_map());
  int calls = 0;
  std::size_t entries = 0;
  img.set_holding_listener([&](const HoldingWrite& w) {
    ++calls;
    entries = w.entries.size();
    EXPECT_EQ(w.rx_time_ns, 77);
  });
  RegisterImage::NamedValue vals[] = {{names::encoder_theta1, 0.1}, {names::encoder_counter, 5}};
  EXPECT_TRUE(img.write_holding_values(vals, 77).ok());
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(entries, 2u);
  EXPECT_NEAR(img.holding()->get(names::encoder_theta1).value, 0.1, 1e-9);
  EXPECT_EQ(img.write_holding_value(names::encoder_d2, 99.0, 78).status, WriteStatus::illegal_value);
  EXPECT_EQ(img.write_holding_value(names::grab_x, 1.0, 78).status, WriteStatus::illegal_address);
  EXPECT_EQ(calls, 1);
}

}  // namespace
}  // namespace tdh::plc
