#include "tdh/drivers/camera/shm_ring.hpp"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <thread>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace tdh::drivers::camera {

namespace {

constexpr std::uint64_t kMagic = 0x5444485f43414d31ULL;  // "TDH_CAM1"
constexpr std::uint32_t kVersion = 2;  // 2: per-camera valid flags in each slot

struct alignas(64) RingHeader {
  std::uint64_t magic;
  std::uint32_t version;
  std::uint32_t width;
  std::uint32_t height;
  std::uint32_t slots;
  std::uint64_t slot_bytes;
  std::atomic<std::uint64_t> written;  // frames published so far
};

struct alignas(64) SlotHeader {
  std::atomic<std::uint64_t> seq;  // odd while being written
  std::uint64_t index;             // which frame (0, 1, ...) the slot holds
  std::uint64_t frame_id;
  std::int64_t capture_ns;
  double joints[3];
  std::uint32_t has_joints;
  std::uint32_t cameras_ok;  // bit 0: left image valid, bit 1: right
};

static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "shared-memory atomics must be lock-free");

std::size_t slot_bytes(int w, int h) {
  const std::size_t raw = sizeof(SlotHeader) + 2 * static_cast<std::size_t>(w) * h;
  return (raw + 63) / 64 * 64;
}

std::size_t total_bytes(int w, int h, int slots) { return sizeof(RingHeader) + slot_bytes(w, h) * slots; }

std::string errno_text(const std::string& what) { return what + ": " + std::strerror(errno); }

// The caller's image is reused when it already has the ring's size and type
// and nobody else holds its buffer (a shallow copy kept elsewhere must not
// change under its owner); otherwise it gets a fresh buffer. A 640x480 pair
// then costs two memcpy per read instead of two allocations (~1 ms of page
// faults) as well.
void prepare_image(cv::Mat& m, int rows, int cols) {
  const bool reusable = m.rows == rows && m.cols == cols && m.type() == CV_8UC1 && m.isContinuous() &&
                        m.u != nullptr && m.u->refcount == 1 && m.data == m.datastart;
  if (!reusable) m = cv::Mat(rows, cols, CV_8UC1);
}

}  // namespace

ShmRingWriter::ShmRingWriter(std::string name, int width, int height, int slots)
    : name_(std::move(name)), width_(width), height_(height), slots_(slots) {
  bytes_ = total_bytes(width, height, slots);
  // A stale segment of a previous run is replaced: readers still mapping it
  // see no new frames, report `lost` and reopen this one.
  shm_unlink(name_.c_str());
  const int fd = shm_open(name_.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
  if (fd < 0) {
    error_ = errno_text("shm_open " + name_);
    return;
  }
  if (ftruncate(fd, static_cast<off_t>(bytes_)) != 0) {
    error_ = errno_text("ftruncate " + name_);
    close(fd);
    return;
  }
  void* p = mmap(nullptr, bytes_, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  if (p == MAP_FAILED) {
    error_ = errno_text("mmap " + name_);
    return;
  }
  auto* h = new (p) RingHeader{};
  h->width = static_cast<std::uint32_t>(width);
  h->height = static_cast<std::uint32_t>(height);
  h->slots = static_cast<std::uint32_t>(slots);
  h->slot_bytes = slot_bytes(width, height);
  h->version = kVersion;
  h->written.store(0, std::memory_order_relaxed);
  auto* bytes = static_cast<std::uint8_t*>(p);
  for (int i = 0; i < slots; ++i) {
    auto* s = new (bytes + sizeof(RingHeader) + i * h->slot_bytes) SlotHeader{};
    s->seq.store(0, std::memory_order_relaxed);
    s->index = ~0ULL;
  }
  // The magic last: a reader never accepts a half-initialised header.
  std::atomic_thread_fence(std::memory_order_release);
  h->magic = kMagic;
  base_ = p;
}

ShmRingWriter::~ShmRingWriter() {
  if (base_) {
    munmap(base_, bytes_);
    shm_unlink(name_.c_str());
  }
}

std::uint64_t ShmRingWriter::frames_written() const {
  return base_ ? static_cast<const RingHeader*>(base_)->written.load(std::memory_order_acquire) : 0;
}

bool ShmRingWriter::write(const StereoFrame& f) {
  if (!base_) return false;
  for (const cv::Mat* m : {&f.left, &f.right}) {
    if (m->type() != CV_8UC1 || m->cols != width_ || m->rows != height_) return false;
  }
  auto* h = static_cast<RingHeader*>(base_);
  const std::uint64_t n = h->written.load(std::memory_order_relaxed);
  auto* bytes = static_cast<std::uint8_t*>(base_);
  auto* slot = reinterpret_cast<SlotHeader*>(bytes + sizeof(RingHeader) + (n % slots_) * h->slot_bytes);
  std::uint8_t* pixels = reinterpret_cast<std::uint8_t*>(slot) + sizeof(SlotHeader);
  const std::uint64_t s = slot->seq.load(std::memory_order_relaxed);
  slot->seq.store(s + 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  slot->index = n;
  slot->frame_id = f.frame_id;
  slot->capture_ns = f.capture_ns;
  slot->has_joints = f.joints ? 1u : 0u;
  slot->cameras_ok = (f.left_ok ? 1u : 0u) | (f.right_ok ? 2u : 0u);
  if (f.joints) {
    slot->joints[0] = f.joints->theta1_rad;
    slot->joints[1] = f.joints->d2_m;
    slot->joints[2] = f.joints->theta3_rad;
  }
  const std::size_t plane = static_cast<std::size_t>(width_) * height_;
  for (int side = 0; side < 2; ++side) {
    const cv::Mat& m = side == 0 ? f.left : f.right;
    std::uint8_t* dst = pixels + side * plane;
    if (m.isContinuous()) {
      std::memcpy(dst, m.data, plane);
    } else {
      for (int y = 0; y < height_; ++y) std::memcpy(dst + y * width_, m.ptr(y), width_);
    }
  }
  slot->seq.store(s + 2, std::memory_order_release);
  h->written.store(n + 1, std::memory_order_release);
  return true;
}

ShmSource::ShmSource(ShmSourceConfig cfg) : cfg_(std::move(cfg)) {}
ShmSource::~ShmSource() { unmap(); }

void ShmSource::unmap() {
  if (base_) munmap(const_cast<void*>(base_), bytes_);
  base_ = nullptr;
}

SourceStatus ShmSource::open() {
  unmap();
  const int fd = shm_open(cfg_.name.c_str(), O_RDONLY, 0);
  if (fd < 0) return SourceStatus::failure(error_ = errno_text("shm_open " + cfg_.name));
  struct stat st {};
  if (fstat(fd, &st) != 0 || static_cast<std::size_t>(st.st_size) < sizeof(RingHeader)) {
    close(fd);
    return SourceStatus::failure(error_ = "shared memory " + cfg_.name + " is too small to be a camera ring");
  }
  const std::size_t size = static_cast<std::size_t>(st.st_size);
  void* p = mmap(nullptr, size, PROT_READ, MAP_SHARED, fd, 0);
  close(fd);
  if (p == MAP_FAILED) return SourceStatus::failure(error_ = errno_text("mmap " + cfg_.name));
  const auto* h = static_cast<const RingHeader*>(p);
  std::atomic_thread_fence(std::memory_order_acquire);
  if (h->magic != kMagic || h->version != kVersion || h->width == 0 || h->height == 0 || h->slots == 0 ||
      total_bytes(static_cast<int>(h->width), static_cast<int>(h->height), static_cast<int>(h->slots)) > size) {
    munmap(p, size);
    return SourceStatus::failure(error_ = "shared memory " + cfg_.name + " is not a TDH camera ring (version 2)");
  }
  base_ = p;
  bytes_ = size;
  width_ = static_cast<int>(h->width);
  height_ = static_cast<int>(h->height);
  slots_ = static_cast<int>(h->slots);
  return SourceStatus::success();
}

SourceStatus ShmSource::start() {
  if (!base_) return SourceStatus::failure(error_ = "shared memory " + cfg_.name + " not open");
  // Only frames published from now on.
  next_index_ = static_cast<const RingHeader*>(base_)->written.load(std::memory_order_acquire);
  last_new_ = std::chrono::steady_clock::now();
  return SourceStatus::success();
}

void ShmSource::stop() { unmap(); }

ReadStatus ShmSource::read(StereoFrame& out, std::chrono::milliseconds timeout) {
  if (!base_) {
    error_ = "shared memory " + cfg_.name + " not open";
    return ReadStatus::lost;
  }
  const auto* h = static_cast<const RingHeader*>(base_);
  const auto* bytes = static_cast<const std::uint8_t*>(base_);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const std::size_t plane = static_cast<std::size_t>(width_) * height_;
  while (true) {
    const std::uint64_t written = h->written.load(std::memory_order_acquire);
    if (written > next_index_) {
      const std::uint64_t n = written - 1;  // the newest frame
      const auto* slot = reinterpret_cast<const SlotHeader*>(bytes + sizeof(RingHeader) + (n % slots_) * h->slot_bytes);
      const std::uint8_t* pixels = reinterpret_cast<const std::uint8_t*>(slot) + sizeof(SlotHeader);
      const std::uint64_t s1 = slot->seq.load(std::memory_order_acquire);
      if ((s1 & 1u) == 0) {
        prepare_image(out.left, height_, width_);
        prepare_image(out.right, height_, width_);
        const std::uint64_t index = slot->index;
        const std::uint64_t frame_id = slot->frame_id;
        const std::int64_t capture_ns = slot->capture_ns;
        const bool has_joints = slot->has_joints != 0;
        const std::uint32_t cameras_ok = slot->cameras_ok;
        const JointSample j{slot->joints[0], slot->joints[1], slot->joints[2]};
        std::memcpy(out.left.data, pixels, plane);
        std::memcpy(out.right.data, pixels + plane, plane);
        std::atomic_thread_fence(std::memory_order_acquire);
        const std::uint64_t s2 = slot->seq.load(std::memory_order_relaxed);
        if (s1 == s2 && index == n) {
          out.frame_id = frame_id;
          out.capture_ns = capture_ns;
          out.joints.reset();
          if (has_joints) out.joints = j;
          out.left_ok = (cameras_ok & 1u) != 0;
          out.right_ok = (cameras_ok & 2u) != 0;
          skipped_ += static_cast<long>(n - next_index_);
          next_index_ = n + 1;
          last_new_ = std::chrono::steady_clock::now();
          return ReadStatus::ok;
        }
      }
      ++torn_;  // overtaken by the writer while copying: try the newest again
      continue;
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - last_new_ > cfg_.lost_after) {
      error_ = "no frame from " + cfg_.name + " for " + std::to_string(cfg_.lost_after.count()) + " ms";
      return ReadStatus::lost;
    }
    if (now >= deadline) return ReadStatus::timeout;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
}

}  // namespace tdh::drivers::camera
