// CRC-32 (ISO-HDLC / zlib polynomial 0xEDB88320, reflected) as MCAP specifies for chunk,
// data-section, summary and attachment checksums.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace modelcap::bag {

// Continues a CRC: crc32Update(crc32Update(0, a), b) == crc32(a + b). Start with 0.
// Uses PCLMULQDQ folding when the CPU has it (about 10 GB/s), a slicing table otherwise.
uint32_t crc32Update(uint32_t crc, const void* data, size_t size);
inline uint32_t crc32(std::string_view bytes) {
  return crc32Update(0, bytes.data(), bytes.size());
}

// CRC of A+B from crc(A), crc(B) and the length of B, without touching the bytes.
uint32_t crc32Combine(uint32_t crcA, uint32_t crcB, uint64_t sizeB);

namespace internal {
uint32_t crc32Portable(uint32_t crc, const void* data, size_t size);  // for tests
}  // namespace internal

}  // namespace modelcap::bag
