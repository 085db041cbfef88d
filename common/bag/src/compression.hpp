// Chunk compression codecs (internal).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "modelcap/bag/buffer.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap::bag::internal {

// Compresses `in` into `out` (replacing its content). codec: "zstd" or "lz4".
Status compress(std::string_view codec, int level, std::string_view in, ByteBuffer& out);

// Decompresses into `out` (replacing its content; its capacity is reused), which must come
// out exactly `uncompressedSize` bytes. When `out` is smaller than that, it grows step by
// step as output is really produced, so a lying size never allocates much more than the
// data holds.
// `where` prefixes error messages ("Chunk record at offset 123").
Status decompress(std::string_view codec, std::string_view in, uint64_t uncompressedSize,
                  ByteBuffer& out, const std::string& where);

}  // namespace modelcap::bag::internal
