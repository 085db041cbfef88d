#include "modelcap/bag/buffer.hpp"

#include <sys/mman.h>

#include <cstdint>
#include <new>

namespace modelcap::bag {
namespace {

constexpr size_t kHuge = size_t{2} << 20;  // x86-64 transparent huge page

// Under AddressSanitizer every buffer comes from new[], so that it sees accesses past the
// storage (it does not see mappings of our own).
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kMapLarge = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kMapLarge = false;
#else
constexpr bool kMapLarge = true;
#endif
#else
constexpr bool kMapLarge = true;
#endif

// A private anonymous mapping of `size` (a multiple of kHuge) bytes at a kHuge boundary,
// advised for huge pages, or nullptr.
char* mapHuge(size_t size) {
  void* raw =
      ::mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) return nullptr;
  const auto base = reinterpret_cast<uintptr_t>(raw);
  const uintptr_t aligned = (base + kHuge - 1) & ~uintptr_t{kHuge - 1};
  if (aligned > base) ::munmap(raw, aligned - base);
  const uintptr_t end = base + size + kHuge;
  if (end > aligned + size) ::munmap(reinterpret_cast<void*>(aligned + size), end - aligned - size);
  char* p = reinterpret_cast<char*>(aligned);
#ifdef MADV_HUGEPAGE
  (void)::madvise(p, size, MADV_HUGEPAGE);  // advice only: without it, ordinary pages
#endif
  return p;
}

}  // namespace

void ByteBuffer::grow(size_t n, bool keep) {
  size_t cap = cap_ + cap_ / 2;
  if (cap < n) cap = n;
  char* fresh = nullptr;
  bool mapped = false;
  if (kMapLarge && cap >= kHuge) {
    cap = (cap + kHuge - 1) & ~(kHuge - 1);
    fresh = mapHuge(cap);
    mapped = fresh != nullptr;
  }
  if (!fresh) fresh = new char[cap];  // default-initialised: not zeroed
  if (keep && size_ > 0) std::memcpy(fresh, data_, size_);
  release(data_, cap_, mapped_);
  data_ = fresh;
  cap_ = cap;
  mapped_ = mapped;
}

void ByteBuffer::release(char* p, size_t cap, bool mapped) noexcept {
  if (!p) return;
  if (mapped) {
    ::munmap(p, cap);
  } else {
    delete[] p;
  }
}

}  // namespace modelcap::bag
