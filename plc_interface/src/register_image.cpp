#include "tdh/plc/register_image.hpp"

#include "tdh/drivers/clock.hpp"

#include <algorithm>
#include <chrono>
#include <limits>

namespace tdh::plc {

std::string_view to_string(WriteStatus s) {
  switch (s) {
    case WriteStatus::ok: return "ok";
    case WriteStatus::illegal_address: return "illegal data address";
    case WriteStatus::illegal_value: return "illegal data value";
  }
  return "?";
}

BlockSnapshot::BlockSnapshot(std::shared_ptr<const RegisterMap> map, Block block)
    : map_(std::move(map)), block_(block) {
  words_.assign(map_->block_size(block), 0);
  entry_time_ns_.assign(map_->entries().size(), 0);
  for (EntryId id : map_->block_entries(block)) {
    const Entry& e = map_->entry(id);
    Encoded enc = e.initial ? encode(e, *e.initial) : encode_invalid(e);
    for (unsigned i = 0; i < e.word_count(); ++i) words_[e.address + i] = enc.words[i];
  }
}

Decoded BlockSnapshot::get(EntryId id) const {
  const Entry& e = map_->entry(id);
  if (e.block != block_) {
    Decoded d;
    d.value = std::numeric_limits<double>::quiet_NaN();
    d.status = CodecStatus::out_of_range;
    return d;
  }
  return decode(e, words_of(e));
}

Decoded BlockSnapshot::get(std::string_view name) const {
  auto id = map_->id(name);
  if (!id) {
    Decoded d;
    d.value = std::numeric_limits<double>::quiet_NaN();
    d.status = CodecStatus::out_of_range;
    return d;
  }
  return get(*id);
}

bool BlockSnapshot::bit(std::string_view entry, std::string_view bit_name) const {
  const Entry* e = map_->find(entry);
  if (!e || e->block != block_) return false;
  auto b = e->bit_index(bit_name);
  return b && ((words_[e->address] >> *b) & 1u) != 0;
}

CodecStatus InputUpdate::set(EntryId id, double value_si) {
  const Entry& e = snap_->map().entry(id);
  if (e.block != Block::input) return CodecStatus::out_of_range;
  Encoded enc = encode(e, value_si);
  for (unsigned i = 0; i < e.word_count(); ++i) snap_->words_[e.address + i] = enc.words[i];
  snap_->entry_time_ns_[id] = now_ns_;
  return enc.status;
}

CodecStatus InputUpdate::set(std::string_view name, double value_si) {
  auto id = snap_->map().id(name);
  if (!id) return CodecStatus::out_of_range;
  return set(*id, value_si);
}

void InputUpdate::set_invalid(std::string_view name) {
  auto id = snap_->map().id(name);
  if (!id) return;
  const Entry& e = snap_->map().entry(*id);
  if (e.block != Block::input) return;
  Encoded enc = encode_invalid(e);
  for (unsigned i = 0; i < e.word_count(); ++i) snap_->words_[e.address + i] = enc.words[i];
  snap_->entry_time_ns_[*id] = now_ns_;
}

bool InputUpdate::set_bit(std::string_view entry, std::string_view bit_name, bool on) {
  auto id = snap_->map().id(entry);
  if (!id) return false;
  const Entry& e = snap_->map().entry(*id);
  if (e.block != Block::input || e.type != ValueType::bits) return false;
  auto b = e.bit_index(bit_name);
  if (!b) return false;
  auto mask = static_cast<std::uint16_t>(1u << *b);
  std::uint16_t& w = snap_->words_[e.address];
  w = on ? static_cast<std::uint16_t>(w | mask) : static_cast<std::uint16_t>(w & ~mask);
  snap_->entry_time_ns_[*id] = now_ns_;
  return true;
}

Decoded InputUpdate::get(std::string_view name) const { return snap_->get(name); }

RegisterImage::RegisterImage(std::shared_ptr<const RegisterMap> map)
    : map_(std::move(map)),
      input_(nullptr),
      holding_(nullptr),
      input_words_(map_->input_size()),
      holding_words_(map_->holding_size()) {
  auto in = std::make_shared<BlockSnapshot>(map_, Block::input);
  auto hold = std::make_shared<BlockSnapshot>(map_, Block::holding);
  in->time_ns_ = hold->time_ns_ = now_ns();
  input_words_.publish(in->words_);
  holding_words_.publish(hold->words_);
  input_.store(std::move(in));
  holding_.store(std::move(hold));
}

std::int64_t RegisterImage::now_ns() { return drivers::monotonic_ns(); }

void RegisterImage::update_input(const std::function<void(InputUpdate&)>& edit) {
  std::lock_guard lock(input_writer_);
  auto copy = std::make_shared<BlockSnapshot>(*input_.load());
  const std::int64_t t = now_ns();
  InputUpdate u(copy, t);
  edit(u);
  copy->generation_ += 1;
  copy->time_ns_ = t;
  input_words_.publish(copy->words_);
  input_.store(std::move(copy));
}

WriteResult RegisterImage::write_holding(std::uint16_t address, std::span<const std::uint16_t> words,
                                         std::int64_t rx_time_ns) {
  return commit_holding(address, words, rx_time_ns);
}

WriteResult RegisterImage::commit_holding(std::uint16_t address, std::span<const std::uint16_t> words,
                                          std::int64_t rx_time_ns) {
  WriteResult res;
  const std::size_t end = std::size_t{address} + words.size();
  if (words.empty() || end > map_->holding_size()) {
    res.status = WriteStatus::illegal_address;
    res.address = static_cast<std::uint16_t>(words.empty() ? address : std::max<std::size_t>(address, map_->holding_size()));
    return res;
  }
  // Validate everything before touching anything: the write is all or nothing.
  std::vector<EntryId> ids;
  ids.reserve(8);
  for (std::size_t a = address; a < end;) {
    auto id = map_->id_at(Block::holding, static_cast<std::uint16_t>(a));
    if (!id) {
      res.status = WriteStatus::illegal_address;
      res.address = static_cast<std::uint16_t>(a);
      return res;
    }
    const Entry& e = map_->entry(*id);
    res.entry = &e;
    res.address = static_cast<std::uint16_t>(a);
    if (!e.writable() || a != e.address || e.address + e.word_count() > end) {
      res.status = WriteStatus::illegal_address;
      return res;
    }
    Decoded d = decode(e, words.subspan(a - address, e.word_count()));
    if (!d.valid()) {
      res.status = WriteStatus::illegal_value;
      res.codec = d.status;
      return res;
    }
    ids.push_back(*id);
    a += e.word_count();
  }
  res = WriteResult{};
  std::shared_ptr<const BlockSnapshot> after;
  {
    std::lock_guard lock(holding_writer_);
    auto copy = std::make_shared<BlockSnapshot>(*holding_.load());
    std::copy(words.begin(), words.end(), copy->words_.begin() + address);
    for (EntryId id : ids) copy->entry_time_ns_[id] = rx_time_ns;
    copy->generation_ += 1;
    copy->time_ns_ = rx_time_ns;
    after = copy;
    holding_words_.publish(copy->words_);
    holding_.store(std::move(copy));
    if (listener_) listener_(HoldingWrite{after, ids, rx_time_ns});
  }
  return res;
}

WriteResult RegisterImage::write_holding_value(std::string_view name, double value_si, std::int64_t rx_time_ns) {
  NamedValue v{name, value_si};
  return write_holding_values(std::span<const NamedValue>(&v, 1), rx_time_ns);
}

WriteResult RegisterImage::write_holding_values(std::span<const NamedValue> values, std::int64_t rx_time_ns) {
  // Same checks as a register write, then all values in one swap.
  WriteResult res;
  if (values.empty()) return res;
  std::vector<std::pair<const Entry*, Encoded>> enc;
  for (const auto& nv : values) {
    const Entry* e = map_->find(nv.name);
    if (!e || e->block != Block::holding || !e->writable()) {
      res.status = WriteStatus::illegal_address;
      res.entry = e;
      return res;
    }
    Encoded en = encode(*e, nv.value_si);
    if (en.status != CodecStatus::ok) {
      res.status = WriteStatus::illegal_value;
      res.entry = e;
      res.codec = en.status;
      return res;
    }
    enc.emplace_back(e, en);
  }
  std::lock_guard lock(holding_writer_);
  auto copy = std::make_shared<BlockSnapshot>(*holding_.load());
  std::vector<EntryId> ids;
  for (const auto& [e, en] : enc) {
    for (unsigned i = 0; i < e->word_count(); ++i) copy->words_[e->address + i] = en.words[i];
    EntryId id = *map_->id(e->name);
    copy->entry_time_ns_[id] = rx_time_ns;
    ids.push_back(id);
  }
  copy->generation_ += 1;
  copy->time_ns_ = rx_time_ns;
  std::shared_ptr<const BlockSnapshot> after = copy;
  holding_words_.publish(copy->words_);
  holding_.store(std::move(copy));
  if (listener_) listener_(HoldingWrite{after, ids, rx_time_ns});
  return res;
}

void RegisterImage::set_holding_listener(std::function<void(const HoldingWrite&)> listener) {
  std::lock_guard lock(holding_writer_);
  listener_ = std::move(listener);
}

}  // namespace tdh::plc
