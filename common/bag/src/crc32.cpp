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

// Folds the four 16-byte accumulators x0..x3 (standing for the 64 bytes before p) over the
// remaining n bytes and reduces them to the raw CRC.
__attribute__((target("pclmul,sse4.1"))) uint32_t finishClmul(__m128i x0, __m128i x1, __m128i x2,
                                                              __m128i x3, const uint8_t* p,
                                                              size_t n) {
  const __m128i k1k2 = _mm_set_epi64x(0x1c6e41596LL, 0x154442bd4LL);
  const __m128i k3k4 = _mm_set_epi64x(0x0ccaa009eLL, 0x1751997d0LL);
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

__attribute__((target("pclmul,sse4.1"))) uint32_t rawClmul(uint32_t c, const uint8_t* p, size_t n) {
  if (n < 128) return rawPortable(c, p, n);
  __m128i x0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  __m128i x1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16));
  __m128i x2 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 32));
  __m128i x3 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 48));
  x0 = _mm_xor_si128(x0, _mm_cvtsi32_si128(static_cast<int>(c)));
  return finishClmul(x0, x1, x2, x3, p + 64, n - 64);
}

// The same fold with 512-bit VPCLMULQDQ: four zmm accumulators (256 bytes) folded 256 bytes
// at a time (constants x^(2048±32) mod P), then reduced to four 16-byte lanes for the tail.
#define MODELCAP_AVX512_TARGET "avx512f,avx512vl,vpclmulqdq,pclmul,sse4.1"
__attribute__((target(MODELCAP_AVX512_TARGET))) inline __m512i fold512(__m512i x, __m512i k,
                                                                       __m512i next) {
  __m512i lo = _mm512_clmulepi64_epi128(x, k, 0x00);
  __m512i hi = _mm512_clmulepi64_epi128(x, k, 0x11);
  return _mm512_ternarylogic_epi64(lo, hi, next, 0x96);  // lo ^ hi ^ next
}

__attribute__((target(MODELCAP_AVX512_TARGET))) uint32_t rawVpclmul(uint32_t c, const uint8_t* p,
                                                                    size_t n) {
  if (n < 512) return rawClmul(c, p, n);
  const __m512i k256 = _mm512_broadcast_i32x4(_mm_set_epi64x(0x1322d1430LL, 0x11542778aLL));
  const __m512i k64 = _mm512_broadcast_i32x4(_mm_set_epi64x(0x1c6e41596LL, 0x154442bd4LL));
  __m512i z0 = _mm512_loadu_si512(p);
  __m512i z1 = _mm512_loadu_si512(p + 64);
  __m512i z2 = _mm512_loadu_si512(p + 128);
  __m512i z3 = _mm512_loadu_si512(p + 192);
  z0 = _mm512_xor_si512(z0, _mm512_zextsi128_si512(_mm_cvtsi32_si128(static_cast<int>(c))));
  p += 256;
  n -= 256;
  while (n >= 256) {
    z0 = fold512(z0, k256, _mm512_loadu_si512(p));
    z1 = fold512(z1, k256, _mm512_loadu_si512(p + 64));
    z2 = fold512(z2, k256, _mm512_loadu_si512(p + 128));
    z3 = fold512(z3, k256, _mm512_loadu_si512(p + 192));
    p += 256;
    n -= 256;
  }
  z1 = fold512(z0, k64, z1);
  z2 = fold512(z1, k64, z2);
  z3 = fold512(z2, k64, z3);
  return finishClmul(_mm512_extracti32x4_epi32(z3, 0), _mm512_extracti32x4_epi32(z3, 1),
                     _mm512_extracti32x4_epi32(z3, 2), _mm512_extracti32x4_epi32(z3, 3), p, n);
}

bool haveVpclmul() {
  static const bool have = __builtin_cpu_supports("avx512f") &&
                           __builtin_cpu_supports("avx512vl") &&
                           __builtin_cpu_supports("vpclmulqdq") &&
                           __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  return have;
}

bool haveClmul() {
  static const bool have = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  return have;
}
#endif

// Polynomial arithmetic modulo P for crc32Combine (as zlib 1.2.12 does it): values are
// reflected, so bit 31 stands for x^0.
constexpr uint32_t multModP(uint32_t a, uint32_t b) {
  uint32_t m = 1u << 31;
  uint32_t p = 0;
  for (;;) {
    if (a & m) {
      p ^= b;
      if ((a & (m - 1)) == 0) break;
    }
    m >>= 1;
    b = (b & 1u) ? (b >> 1) ^ kPoly : b >> 1;
  }
  return p;
}
struct PowerTable {
  uint32_t x2n[64]{};  // x^(2^k) mod P
  constexpr PowerTable() {
    uint32_t p = 1u << 30;  // x^1
    x2n[0] = p;
    for (int k = 1; k < 64; ++k) x2n[k] = p = multModP(p, p);
  }
};
constexpr PowerTable kPowers;
// x^(n * 2^k) mod P.
uint32_t x2nModP(uint64_t n, unsigned k) {
  uint32_t p = 1u << 31;  // x^0
  for (; n != 0; n >>= 1, ++k) {
    if (n & 1u) p = multModP(kPowers.x2n[k & 63], p);
  }
  return p;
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
  if (haveVpclmul()) return ~rawVpclmul(~crc, p, size);
  if (haveClmul()) return ~rawClmul(~crc, p, size);
#endif
  return ~rawPortable(~crc, p, size);
}

uint32_t crc32Combine(uint32_t crcA, uint32_t crcB, uint64_t sizeB) {
  // crc(A+B) = crcA * x^(8 sizeB) + crcB (mod P): about 40 multiplications, not 40 matrix
  // squarings.
  if (sizeB == 0) return crcA;
  return multModP(x2nModP(sizeB, 3), crcA) ^ crcB;
}

}  // namespace modelcap::bag
