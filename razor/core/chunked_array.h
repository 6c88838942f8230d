// An array that grows while other threads read it: fixed-size chunks whose addresses never
// move, so a reader never sees a reallocation. Entries are allocated by an atomic counter; an
// entry is published to readers by whatever release store names its index (the chunk pointer
// is stored before any entry in it is published, so a relaxed load of it suffices).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>

namespace razor {

template <typename T>
class ChunkedArray {
 public:
  static constexpr int kBits = 14;
  static constexpr uint32_t kSize = 1u << kBits, kMaxChunks = 1u << 16;
  ChunkedArray() : chunks_(new std::atomic<T*>[kMaxChunks]()) {}
  ~ChunkedArray() {
    for (uint32_t c = 0; c < kMaxChunks; ++c) delete[] chunks_[c].load();
  }
  ChunkedArray(const ChunkedArray&) = delete;
  ChunkedArray& operator=(const ChunkedArray&) = delete;

  T& operator[](uint32_t i) const { return chunks_[i >> kBits].load(std::memory_order_relaxed)[i & (kSize - 1)]; }
  // n consecutive entries (n a power of two up to 2, always the same n for one array: runs
  // never straddle a chunk). Chunks are kept by reset(), so entries keep their last values.
  uint32_t allocate(uint32_t n) {
    const uint32_t i = size_.fetch_add(n, std::memory_order_relaxed);
    const uint32_t c = i >> kBits;
    if (c >= kMaxChunks) throw std::length_error("ChunkedArray: more than 2^30 entries");
    if (!chunks_[c].load(std::memory_order_acquire)) {
      T* fresh = new T[kSize]();
      T* expected = nullptr;
      if (!chunks_[c].compare_exchange_strong(expected, fresh, std::memory_order_acq_rel)) delete[] fresh;
    }
    return i;
  }
  void reset() { size_.store(0); }
  uint32_t size() const { return size_.load(std::memory_order_relaxed); }
  size_t bytes() const { return size_t(size()) * sizeof(T); }

 private:
  std::unique_ptr<std::atomic<T*>[]> chunks_;
  std::atomic<uint32_t> size_{0};
};

}  // namespace razor
