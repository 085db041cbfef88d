// ByteBuffer: a growable byte buffer for the readers' record and chunk bytes.
//
// Unlike std::string it never zero-fills what it grows into and never gives memory back
// (clear() and smaller resizes keep the capacity). A reader that reuses one ByteBuffer per
// record or chunk therefore touches fresh pages only until the buffer has reached the
// largest size it needs; with a fresh multi-megabyte std::string per record, every record
// paid for page faults and a memset of memory it was about to overwrite anyway.
// Buffers of 2 MiB and more are mapped on their own, 2 MiB-aligned and advised for
// transparent huge pages: touching fresh memory then costs one fault per 2 MiB instead of
// one per 4 KiB (on the project's build VMs a 4 KiB fault costs ~25 us, i.e. fresh memory
// fills at ~160 MB/s, against ~10 GB/s with huge pages).
#pragma once

#include <cstddef>
#include <cstring>
#include <string_view>
#include <utility>

namespace modelcap::bag {

class ByteBuffer {
 public:
  ByteBuffer() = default;
  ByteBuffer(ByteBuffer&& o) noexcept
      : data_(std::exchange(o.data_, nullptr)),
        size_(std::exchange(o.size_, 0)),
        cap_(std::exchange(o.cap_, 0)),
        mapped_(std::exchange(o.mapped_, false)) {}
  ~ByteBuffer() { release(data_, cap_, mapped_); }
  ByteBuffer& operator=(ByteBuffer&& o) noexcept {
    ByteBuffer(std::move(o)).swap(*this);
    return *this;
  }
  ByteBuffer(const ByteBuffer&) = delete;
  ByteBuffer& operator=(const ByteBuffer&) = delete;

  char* data() { return data_; }
  const char* data() const { return data_; }
  size_t size() const { return size_; }
  size_t capacity() const { return cap_; }
  bool empty() const { return size_ == 0; }
  std::string_view view() const { return {data_, size_}; }
  operator std::string_view() const { return view(); }  // NOLINT: a buffer is its bytes

  // Size n; the first min(size(), n) bytes are kept, the rest is uninitialised.
  void resize(size_t n) {
    if (n > cap_) grow(n, true);
    size_ = n;
  }
  // Size n with unspecified content (no copy of the old bytes when it has to grow): for
  // buffers that are about to be overwritten whole.
  void resizeForOverwrite(size_t n) {
    if (n > cap_) grow(n, false);
    size_ = n;
  }
  void clear() { size_ = 0; }
  void append(const void* p, size_t n) {
    const size_t old = size_;
    resize(old + n);
    if (n > 0) std::memcpy(data_ + old, p, n);
  }
  void swap(ByteBuffer& o) noexcept {
    std::swap(data_, o.data_);
    std::swap(size_, o.size_);
    std::swap(cap_, o.cap_);
    std::swap(mapped_, o.mapped_);
  }

 private:
  // Replaces the storage with at least n bytes (geometric growth, for append()); throws
  // std::bad_alloc when memory is exhausted, as new does.
  void grow(size_t n, bool keep);
  static void release(char* p, size_t cap, bool mapped) noexcept;

  char* data_ = nullptr;
  size_t size_ = 0;
  size_t cap_ = 0;
  bool mapped_ = false;  // mmap'ed (large) rather than new[]'ed
};

}  // namespace modelcap::bag
