#include "tdh/plc/block_mirror.hpp"

namespace tdh::plc {

BlockMirror::BlockMirror(std::size_t words) : size_(words) {
  for (Slot& s : slots_) s.words = std::vector<std::atomic<std::uint16_t>>(words);
}

void BlockMirror::publish(std::span<const std::uint16_t> words) {
  const std::uint64_t last = latest_.load(std::memory_order_relaxed);
  const std::uint64_t number = last / kSlots + 1;
  const std::size_t next = static_cast<std::size_t>((last % kSlots + 1) % kSlots);
  Slot& s = slots_[next];
  const std::uint64_t seq = s.seq.load(std::memory_order_relaxed);
  s.seq.store(seq + 1, std::memory_order_relaxed);
  // The odd counter is visible before any new word (seqlock writer side).
  std::atomic_thread_fence(std::memory_order_release);
  for (std::size_t i = 0; i < size_ && i < words.size(); ++i) s.words[i].store(words[i], std::memory_order_relaxed);
  s.publish.store(number, std::memory_order_relaxed);
  s.seq.store(seq + 2, std::memory_order_release);
  latest_.store(number * kSlots + next, std::memory_order_release);
}

bool BlockMirror::read(std::size_t address, std::span<std::uint16_t> out) const {
  if (address + out.size() > size_) return false;
  for (;;) {
    const std::uint64_t latest = latest_.load(std::memory_order_acquire);
    const Slot& s = slots_[latest % kSlots];
    const std::uint64_t before = s.seq.load(std::memory_order_acquire);
    if (before & 1u) continue;  // lapped: `latest` has moved on to a finished slot
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = s.words[address + i].load(std::memory_order_relaxed);
    const std::uint64_t held = s.publish.load(std::memory_order_relaxed);
    // Every word is read before the counter is checked again (seqlock reader side).
    std::atomic_thread_fence(std::memory_order_acquire);
    // One publish's words, and the one `latest` named (not a later refill).
    if (s.seq.load(std::memory_order_relaxed) == before && held == latest / kSlots) return true;
  }
}

}  // namespace tdh::plc
