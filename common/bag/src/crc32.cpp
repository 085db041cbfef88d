#include "modelcap/bag/crc32.hpp"

#include <array>
#include <cstring>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MODELCAP_CRC_X86 1
#endif

namespace modelcap::bag {
namespace {

constexpr uint32_t kPoly = 0xEDB88320u;

struct Tables {
  std::array<std::array<uint32_t, 256>, 8> t{};
  constexpr Tables() {
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ kPoly : c >> 1;
      t[0][i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i) {
      for (size_t s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFFu];
    }
  }
};
constexpr Tables kTables;

// Raw register update (no pre/post inversion).
uint32_t rawPortable(uint32_t c, const uint8_t* p, size_t n) {
  const auto& t = kTables.t;
  while (n >= 8) {
    uint32_t lo;
    uint32_t hi;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    lo ^= c;
    c = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^
        t[3][hi & 0xFF] ^ t[2][(hi >> 8) & 0xFF] ^ t[1][(hi >> 16) & 0xFF] ^ t[0][hi >> 24];
    p += 8;
    n -= 8;
  }
  while (n--) c = (c >> 8) ^ t[0][(c ^ *p++) & 0xFF];
  return c;
}

#ifdef MODELCAP_CRC_X86
// Folds 64-byte blocks with carry-less multiplication (Intel's "Fast CRC computation for
// generic polynomials using PCLMULQDQ"); the 16-byte remainder keeps the same raw CRC,
// which the table finishes. Constants are x^k mod P for the reflected polynomial.
__attribute__((target("pclmul,sse4.1"))) inline __m128i fold(__m128i x, __m128i k, __m128i next) {
  __m128i lo = _mm_clmulepi64_si128(x, k, 0x00);
  __m128i hi = _mm_clmulepi64_si128(x, k, 0x11);
  return _mm_xor_si128(_mm_xor_si128(lo, hi), next);
}

__attribute__((target("pclmul,sse4.1"))) uint32_t rawClmul(uint32_t c, const uint8_t* p,
                                                           size_t n) {
  if (n < 128) return rawPortable(c, p, n);
  const __m128i k1k2 = _mm_set_epi64x(0x1c6e41596LL, 0x154442bd4LL);
  const __m128i k3k4 = _mm_set_epi64x(0x0ccaa009eLL, 0x1751997d0LL);
  __m128i x0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  __m128i x1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16));
  __m128i x2 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 32));
  __m128i x3 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 48));
  x0 = _mm_xor_si128(x0, _mm_cvtsi32_si128(static_cast<int>(c)));
  p += 64;
  n -= 64;
  while (n >= 64) {
    x0 = fold(x0, k1k2, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
    x1 = fold(x1, k1k2, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16)));
    x2 = fold(x2, k1k2, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 32)));
    x3 = fold(x3, k1k2, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 48)));
    p += 64;
    n -= 64;
  }
  x0 = fold(x0, k3k4, x1);
  x0 = fold(x0, k3k4, x2);
  x0 = fold(x0, k3k4, x3);
  while (n >= 16) {
    x0 = fold(x0, k3k4, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
    p += 16;
    n -= 16;
  }
  alignas(16) uint8_t rest[16];
  _mm_store_si128(reinterpret_cast<__m128i*>(rest), x0);
  uint32_t r = rawPortable(0, rest, 16);
  return rawPortable(r, p, n);
}

bool haveClmul() {
  static const bool have = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  return have;
}
#endif

// GF(2) 32x32 matrix helpers for crc32Combine.
uint32_t gf2Times(const uint32_t* mat, uint32_t vec) {
  uint32_t sum = 0;
  for (int i = 0; vec; ++i, vec >>= 1) {
    if (vec & 1u) sum ^= mat[i];
  }
  return sum;
}
void gf2Square(uint32_t* square, const uint32_t* mat) {
  for (int n = 0; n < 32; ++n) square[n] = gf2Times(mat, mat[n]);
}

}  // namespace

namespace internal {
uint32_t crc32Portable(uint32_t crc, const void* data, size_t size) {
  return ~rawPortable(~crc, static_cast<const uint8_t*>(data), size);
}
}  // namespace internal

uint32_t crc32Update(uint32_t crc, const void* data, size_t size) {
  const auto* p = static_cast<const uint8_t*>(data);
#ifdef MODELCAP_CRC_X86
  if (haveClmul()) return ~rawClmul(~crc, p, size);
#endif
  return ~rawPortable(~crc, p, size);
}

uint32_t crc32Combine(uint32_t crcA, uint32_t crcB, uint64_t sizeB) {
  if (sizeB == 0) return crcA;
  uint32_t even[32];
  uint32_t odd[32];
  odd[0] = kPoly;  // operator for one zero bit
  uint32_t row = 1;
  for (int n = 1; n < 32; ++n) {
    odd[n] = row;
    row <<= 1;
  }
  gf2Square(even, odd);  // two zero bits
  gf2Square(odd, even);  // four zero bits
  do {
    gf2Square(even, odd);
    if (sizeB & 1u) crcA = gf2Times(even, crcA);
    sizeB >>= 1;
    if (sizeB == 0) break;
    gf2Square(odd, even);
    if (sizeB & 1u) crcA = gf2Times(odd, crcA);
    sizeB >>= 1;
  } while (sizeB != 0);
  return crcA ^ crcB;
}

}  // namespace modelcap::bag
