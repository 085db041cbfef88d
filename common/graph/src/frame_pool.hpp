// Reusable buffers for large outgoing frames, handed to ZeroMQ without a copy.
//
// A fresh multi-megabyte allocation comes from mmap (or from a heap glibc trims back to
// the kernel), so every page of it is faulted in and zero-filled again before the
// serializer writes it: for a 1 MiB frame that costs about as much as the copy itself.
// The pool keeps buffers that ZeroMQ has finished with (it calls the free function from
// its I/O thread once the frame is written to every peer) and gives them back to the next
// message, so a steady stream touches the same, already mapped pages.
//
// That only works while the stream's frames in flight (handed to ZeroMQ, not yet written
// out) are few: a publisher that runs hundreds of frames ahead of a slower socket has
// hundreds of fresh buffers in flight, whatever the pool keeps. So the pool also bounds
// the bytes in flight: a reliable publisher waits for room (back-pressure, as at the
// high-water mark) before it builds the next large frame.
#pragma once

#include <zmq.hpp>

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <new>
#include <vector>

namespace modelcap::internal {

class FramePool : public std::enable_shared_from_this<FramePool> {
 public:
  // Frames below this size are cheap to allocate: ZeroMQ allocates them itself.
  static constexpr size_t kMinPooled = 64 * 1024;

  // `maxFree` buffers and `maxFreeBytes` bytes at most wait for reuse; waitForRoom() keeps
  // the bytes of pooled frames in flight within `maxInFlightBytes`.
  static std::shared_ptr<FramePool> create(size_t maxFree = 64, size_t maxFreeBytes = 32u << 20,
                                           size_t maxInFlightBytes = 32u << 20) {
    return std::shared_ptr<FramePool>(new FramePool(maxFree, maxFreeBytes, maxInFlightBytes));
  }

  ~FramePool() {
    for (Block* b : free_) {
      b->~Block();
      std::free(b);
    }
  }

  // A message of `size` bytes (contents uninitialised) whose buffer returns to the pool
  // once ZeroMQ and every copy of the message have released it.
  zmq::message_t make(size_t size) {
    if (size < kMinPooled) return zmq::message_t(size);
    Block* b = take(size);
    b->pool = shared_from_this();
    try {
      return zmq::message_t(b->data(), size, &FramePool::release, b);
    } catch (...) {
      release(b->data(), b);
      throw;
    }
  }

  // Waits until a frame of `size` bytes fits within the in-flight budget, or until fewer
  // than `keep` + 1 pooled frames are in flight (frames a latched history holds stay in
  // flight for good; one frame larger than the budget always goes). False after `timeout`.
  bool waitForRoom(size_t size, size_t keep, std::chrono::milliseconds timeout) {
    if (size < kMinPooled) return true;
    std::unique_lock<std::mutex> lock(mutex_);
    return released_.wait_for(lock, timeout, [&] {
      return inFlight_ <= keep || inFlightBytes_ + size <= maxInFlightBytes_;
    });
  }

  // For tests: buffers waiting for reuse, buffers ever allocated, bytes in flight.
  size_t inFlightBytes() {
    std::lock_guard<std::mutex> lock(mutex_);
    return inFlightBytes_;
  }
  size_t freeCount() {
    std::lock_guard<std::mutex> lock(mutex_);
    return free_.size();
  }
  size_t allocations() {
    std::lock_guard<std::mutex> lock(mutex_);
    return allocations_;
  }

 private:
  struct Block {
    std::shared_ptr<FramePool> pool;  // set while a message owns the block
    size_t capacity = 0;
    uint8_t* data() { return reinterpret_cast<uint8_t*>(this) + kHeader; }
  };
  static constexpr size_t kHeader = (sizeof(Block) + 63) / 64 * 64;

  FramePool(size_t maxFree, size_t maxFreeBytes, size_t maxInFlightBytes)
      : maxFree_(maxFree), maxFreeBytes_(maxFreeBytes), maxInFlightBytes_(maxInFlightBytes) {}

  Block* take(size_t size) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      // The smallest free block that fits without wasting more than half of it.
      size_t best = free_.size();
      for (size_t i = 0; i < free_.size(); ++i) {
        size_t c = free_[i]->capacity;
        if (c >= size && c / 2 <= size && (best == free_.size() || c < free_[best]->capacity)) {
          best = i;
        }
      }
      if (best != free_.size()) {
        Block* b = free_[best];
        free_[best] = free_.back();
        free_.pop_back();
        freeBytes_ -= b->capacity;
        ++inFlight_;
        inFlightBytes_ += b->capacity;
        return b;
      }
      ++allocations_;
    }
    // Room for slightly larger messages of the same stream (a size that varies a little).
    size_t capacity = (size + size / 16 + 4095) / 4096 * 4096;
    void* mem = std::malloc(kHeader + capacity);
    if (!mem) throw std::bad_alloc();
    Block* b = new (mem) Block();
    b->capacity = capacity;
    std::lock_guard<std::mutex> lock(mutex_);
    ++inFlight_;
    inFlightBytes_ += capacity;
    return b;
  }

  // ZeroMQ's free function; runs on whichever thread drops the last reference.
  static void release(void*, void* hint) {
    Block* b = static_cast<Block*>(hint);
    std::shared_ptr<FramePool> pool = std::move(b->pool);
    if (!pool || !pool->put(b)) {
      b->~Block();
      std::free(b);
    }
    // `pool` may be the last reference: the pool (and its free blocks) go here.
  }

  bool put(Block* b) {
    bool kept = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      --inFlight_;
      inFlightBytes_ -= b->capacity;
      if (free_.size() < maxFree_ && freeBytes_ + b->capacity <= maxFreeBytes_) {
        free_.push_back(b);
        freeBytes_ += b->capacity;
        kept = true;
      }
    }
    released_.notify_all();
    return kept;
  }

  const size_t maxFree_, maxFreeBytes_, maxInFlightBytes_;
  std::mutex mutex_;
  std::condition_variable released_;
  size_t inFlight_ = 0, inFlightBytes_ = 0;
  std::vector<Block*> free_;
  size_t freeBytes_ = 0;
  size_t allocations_ = 0;
};

}  // namespace modelcap::internal
