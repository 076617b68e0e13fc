#pragma once
// The latest words of one register block, for fieldbus readers on their hot
// path (the Modbus servers answer every FC03/FC04 from here).
//
// A ring of four slots, each under its own sequence counter (a seqlock per
// slot). The one writer (RegisterImage, under the block's writer mutex)
// fills the slot after the published one and then points `latest` at it, so
// a reader never copies a slot that is being written unless the writer has
// lapped the ring during its copy (three more swaps); then the counter
// tells, and the reader copies the newer slot. read() therefore never waits
// for the writer (a preempted publisher cannot stall a Modbus reply, unlike
// the lock of the snapshot cell), never allocates, and hands
// out words of one swap only, so no 32-bit value is ever torn.
//
// Nor does a reader ever go back in time. `latest` carries the publish's
// number with its slot, and each slot the number of the publish it holds:
// a copy of a slot the writer has refilled since `latest` named it (it
// lapped the ring) is not handed out but taken again from the slot `latest`
// names now. Handing out that newer copy would let the reader's next read,
// made before the writer's store of `latest` reaches it, return the older
// publish `latest` still names (ThreadSanitizer's slow readers showed it).

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace tdh::plc {

class BlockMirror {
 public:
  explicit BlockMirror(std::size_t words);
  BlockMirror(const BlockMirror&) = delete;
  BlockMirror& operator=(const BlockMirror&) = delete;

  std::size_t size() const { return size_; }
  // Single writer. `words` must have size() elements.
  void publish(std::span<const std::uint16_t> words);
  // Copies words [address, address + out.size()) of the latest publish.
  // False (out untouched): the range is outside the block.
  bool read(std::size_t address, std::span<std::uint16_t> out) const;

 private:
  static constexpr std::size_t kSlots = 4;
  struct alignas(64) Slot {
    std::atomic<std::uint64_t> seq{0};  // odd while the writer fills the slot
    std::atomic<std::uint64_t> publish{0};  // the number of the publish it holds
    std::vector<std::atomic<std::uint16_t>> words;
  };
  std::size_t size_;
  std::array<Slot, kSlots> slots_;
  // publish number * kSlots + slot index of the latest publish
  std::atomic<std::uint64_t> latest_{0};
};

}  // namespace tdh::plc
