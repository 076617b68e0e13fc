#pragma once
// The register image: the current content of both register blocks, shared
// between the publisher (the vision pipeline, link-test), the fieldbus
// servers (Modbus TCP/RTU, CAN) and the handshake.
//
// Each block is an immutable BlockSnapshot behind a shared_ptr
// (SnapshotCell). A writer copies the latest snapshot, edits the copy and
// swaps it in whole; a reader takes one shared_ptr and answers a whole
// request from it. So a PLC reading the input block in one FC04 never sees a
// torn 32-bit value or half of a result. Readers and the publisher share
// only the cell's lock, held for one pointer copy or swap, never for the
// copy or the edit. Writers of the same block serialise on a small mutex
// (copy + swap of ~50 words). The fieldbus servers read words without any
// lock from the blocks' mirrors (read_words).
//
//   image.update_input([&](InputUpdate& u) {
//     u.set(names::grab_x, p.x_m);
//     u.set_bit(names::status, names::bit_results_valid, true);
//   });
//   auto snap = image.input();               // one pointer copy
//   Decoded x = snap->get("grab_x");
#include "tdh/plc/block_mirror.hpp"
#include "tdh/plc/codec.hpp"
#include "tdh/plc/register_map.hpp"
#include "tdh/plc/snapshot_cell.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string_view>
#include <vector>

namespace tdh::plc {

class BlockSnapshot {
 public:
  BlockSnapshot(std::shared_ptr<const RegisterMap> map, Block block);

  Block block() const { return block_; }
  const RegisterMap& map() const { return *map_; }
  std::span<const std::uint16_t> words() const { return words_; }
  // Increments with every swap of this block.
  std::uint64_t generation() const { return generation_; }
  // Steady-clock nanoseconds of the swap.
  std::int64_t time_ns() const { return time_ns_; }
  // Holding block: steady-clock ns at which the fieldbus received the last
  // accepted write of the entry (0: never written). Input block: time the
  // entry was last set.
  std::int64_t entry_time_ns(EntryId id) const { return entry_time_ns_[id]; }

  Decoded get(EntryId id) const;
  // Unknown name: a Decoded with status out_of_range and NaN.
  Decoded get(std::string_view name) const;
  bool bit(std::string_view entry, std::string_view bit_name) const;
  std::span<const std::uint16_t> words_of(const Entry& e) const { return {words_.data() + e.address, e.word_count()}; }

 private:
  friend class RegisterImage;
  friend class InputUpdate;
  std::shared_ptr<const RegisterMap> map_;
  Block block_;
  std::vector<std::uint16_t> words_;
  std::vector<std::int64_t> entry_time_ns_;
  std::uint64_t generation_ = 0;
  std::int64_t time_ns_ = 0;
};

// A private copy of the input block handed to an update function.
class InputUpdate {
 public:
  // Encodes by the codec rules; an invalid value writes the invalid code.
  CodecStatus set(EntryId id, double value_si);
  CodecStatus set(std::string_view name, double value_si);  // unknown name: out_of_range, nothing written
  void set_invalid(std::string_view name);
  bool set_bit(std::string_view entry, std::string_view bit_name, bool on);  // false: unknown entry/bit
  Decoded get(std::string_view name) const;
  const RegisterMap& map() const { return snap_->map(); }

 private:
  friend class RegisterImage;
  explicit InputUpdate(std::shared_ptr<BlockSnapshot> s, std::int64_t now_ns) : snap_(std::move(s)), now_ns_(now_ns) {}
  std::shared_ptr<BlockSnapshot> snap_;
  std::int64_t now_ns_;
};

// Outcome of a fieldbus write; maps one-to-one on Modbus exceptions.
enum class WriteStatus : std::uint8_t {
  ok,
  illegal_address,  // unmapped, read-only, or only part of a 32-bit entry: Modbus exception 02
  illegal_value,    // NaN/invalid code, outside the range, undefined enum/bit: exception 03
};
std::string_view to_string(WriteStatus s);

struct WriteResult {
  WriteStatus status = WriteStatus::ok;
  const Entry* entry = nullptr;  // the offending entry, when there is one
  CodecStatus codec = CodecStatus::ok;
  std::uint16_t address = 0;     // the offending register
  bool ok() const { return status == WriteStatus::ok; }
};

// Passed to the holding listener after every accepted write, on the writer's thread.
struct HoldingWrite {
  std::shared_ptr<const BlockSnapshot> snapshot;  // the block after the write
  std::span<const EntryId> entries;               // entries written by this request
  std::int64_t rx_time_ns = 0;                    // when the transport received it
};

class RegisterImage {
 public:
  explicit RegisterImage(std::shared_ptr<const RegisterMap> map);

  const RegisterMap& map() const { return *map_; }
  const std::shared_ptr<const RegisterMap>& map_ptr() const { return map_; }

  // Waits for a writer at most for its pointer swap, never for its copy or edit.
  std::shared_ptr<const BlockSnapshot> input() const { return input_.load(); }
  std::shared_ptr<const BlockSnapshot> holding() const { return holding_.load(); }
  std::shared_ptr<const BlockSnapshot> snapshot(Block b) const { return b == Block::input ? input() : holding(); }
  // Copies registers [address, address + out.size()) of the latest swap of
  // block `b` into `out`: the words of one swap (never torn), without a lock,
  // without waiting for a writer and without allocating (BlockMirror). The
  // Modbus servers answer reads this way. False: outside the block.
  bool read_words(Block b, std::uint16_t address, std::span<std::uint16_t> out) const {
    return (b == Block::input ? input_words_ : holding_words_).read(address, out);
  }

  // Copies the latest input block, lets `edit` change it, swaps it in whole.
  void update_input(const std::function<void(InputUpdate&)>& edit);

  // A fieldbus write of `words` starting at `address` of the holding block.
  // All or nothing: every register must belong to a writable entry, 32-bit
  // entries must be written whole, every value must decode valid.
  WriteResult write_holding(std::uint16_t address, std::span<const std::uint16_t> words, std::int64_t rx_time_ns);
  // The same path by name in SI (CAN receiver, tests): encodes, then validates as above.
  WriteResult write_holding_value(std::string_view name, double value_si, std::int64_t rx_time_ns);
  struct NamedValue {
    std::string_view name;
    double value_si;
  };
  // Several entries in one atomic write (one CAN frame carrying theta1/d2/theta3 + counter).
  WriteResult write_holding_values(std::span<const NamedValue> values, std::int64_t rx_time_ns);

  // One listener (the service / link-test); must be quick and must not write the holding block.
  void set_holding_listener(std::function<void(const HoldingWrite&)> listener);

  // Steady-clock nanoseconds, the time base of every *_ns in this interface.
  static std::int64_t now_ns();

 private:
  WriteResult commit_holding(std::uint16_t address, std::span<const std::uint16_t> words, std::int64_t rx_time_ns);
  std::shared_ptr<const RegisterMap> map_;
  SnapshotCell<const BlockSnapshot> input_;
  SnapshotCell<const BlockSnapshot> holding_;
  // Written with every swap, under the block's writer mutex.
  BlockMirror input_words_;
  BlockMirror holding_words_;
  std::mutex input_writer_;
  std::mutex holding_writer_;
  std::function<void(const HoldingWrite&)> listener_;
};

}  // namespace tdh::plc
