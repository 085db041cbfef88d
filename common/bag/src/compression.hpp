// Chunk compression codecs (internal).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "modelcap/core/status.hpp"

namespace modelcap::bag::internal {

// Compresses `in` into `out` (replacing its content). codec: "zstd" or "lz4".
Status compress(std::string_view codec, int level, std::string_view in, std::string& out);

// Decompresses into `out`, which must come out exactly `uncompressedSize` bytes. Output is
// produced incrementally, so a lying size never allocates more than the data really holds.
// `where` prefixes error messages ("Chunk record at offset 123").
Status decompress(std::string_view codec, std::string_view in, uint64_t uncompressedSize,
                  std::string& out, const std::string& where);

}  // namespace modelcap::bag::internal
