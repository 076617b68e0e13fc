#pragma once
// One shared_ptr that a writer replaces while other threads take copies of
// it: the register image keeps each block's latest snapshot in one.
//
// A mutex guards the pointer, held only to copy it (one reference-count
// increment) or to swap it (two pointer moves); the old snapshot is released
// after the lock is dropped, so a reader never waits for a deallocation.
//
// Not std::atomic<std::shared_ptr>: libstdc++ 12 locks that with the low bit
// of its control-block pointer and, in load(), releases the bit with
// memory_order_relaxed after reading the stored raw pointer. Nothing then
// orders that read before the next store's write of the pointer, which is a
// data race under the C++ memory model (ThreadSanitizer reports it, and stops
// reporting it when that unlock is made a release). x86 orders it in
// hardware, a weaker CPU need not. A mutex is correct under the model and
// ThreadSanitizer sees it; bench/plc (tdh_bench_plc) measures both.
#include <memory>
#include <mutex>
#include <utility>

namespace tdh::plc {

template <class T>
class SnapshotCell {
 public:
  explicit SnapshotCell(std::shared_ptr<T> value) : value_(std::move(value)) {}
  SnapshotCell(const SnapshotCell&) = delete;
  SnapshotCell& operator=(const SnapshotCell&) = delete;

  std::shared_ptr<T> load() const {
    std::lock_guard lock(mutex_);
    return value_;
  }
  void store(std::shared_ptr<T> value) {
    {
      std::lock_guard lock(mutex_);
      value_.swap(value);
    }
    // `value` (the previous snapshot) is released here, outside the lock.
  }

 private:
  mutable std::mutex mutex_;
  std::shared_ptr<T> value_;
};

}  // namespace tdh::plc
