#include "compression.hpp"

#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <memory>

#include "modelcap/core/strings.hpp"

namespace modelcap::bag::internal {
namespace {

struct ZstdCtx {
  ZSTD_CCtx* c = ZSTD_createCCtx();
  ZSTD_DCtx* d = ZSTD_createDCtx();
  ~ZstdCtx() {
    ZSTD_freeCCtx(c);
    ZSTD_freeDCtx(d);
  }
};
ZstdCtx& zstdCtx() {
  thread_local ZstdCtx ctx;
  return ctx;
}

// Grows `out` step by step: never more than twice what has really been produced + 1 MiB.
size_t nextCapacity(size_t produced, uint64_t limit) {
  uint64_t want = std::max<uint64_t>(produced * 2, produced + (1u << 20));
  return static_cast<size_t>(std::min<uint64_t>(want, limit));
}

}  // namespace

Status compress(std::string_view codec, int level, std::string_view in, ByteBuffer& out) {
  if (codec == "zstd") {
    out.resizeForOverwrite(ZSTD_compressBound(in.size()));
    size_t n = ZSTD_compressCCtx(zstdCtx().c, out.data(), out.size(), in.data(), in.size(), level);
    if (ZSTD_isError(n))
      return internalError(str("zstd compression failed: ", ZSTD_getErrorName(n)));
    out.resize(n);
    return Status::ok();
  }
  if (codec == "lz4") {
    LZ4F_preferences_t prefs{};
    prefs.frameInfo.contentSize = in.size();
    prefs.frameInfo.blockSizeID = LZ4F_max4MB;
    prefs.compressionLevel = level;
    out.resizeForOverwrite(LZ4F_compressFrameBound(in.size(), &prefs));
    size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), &prefs);
    if (LZ4F_isError(n))
      return internalError(str("lz4 compression failed: ", LZ4F_getErrorName(n)));
    out.resize(n);
    return Status::ok();
  }
  return invalidArgument(str("unknown compression '", codec, "'"));
}

Status decompress(std::string_view codec, std::string_view in, uint64_t uncompressedSize,
                  ByteBuffer& out, const std::string& where) {
  // Start with what the buffer already holds (reused across chunks) or the first step.
  auto firstSize = [&] {
    return static_cast<size_t>(std::max<uint64_t>(
        std::min<uint64_t>(out.capacity(), uncompressedSize), nextCapacity(0, uncompressedSize)));
  };
  if (codec == "zstd") {
    ZSTD_DCtx* d = zstdCtx().d;
    ZSTD_DCtx_reset(d, ZSTD_reset_session_only);
    unsigned long long declared = ZSTD_getFrameContentSize(in.data(), in.size());
    if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared != ZSTD_CONTENTSIZE_ERROR &&
        declared != uncompressedSize) {
      return dataLoss(
          str(where, ": zstd frame holds ", declared, " bytes, chunk says ", uncompressedSize));
    }
    ZSTD_inBuffer ib{in.data(), in.size(), 0};
    size_t produced = 0;
    out.resizeForOverwrite(firstSize());
    for (;;) {
      ZSTD_outBuffer ob{out.data(), out.size(), produced};
      size_t r = ZSTD_decompressStream(d, &ob, &ib);
      produced = ob.pos;
      if (ZSTD_isError(r)) {
        return dataLoss(str(where, ": zstd decompression failed: ", ZSTD_getErrorName(r)));
      }
      if (r == 0) {
        if (ib.pos != ib.size) return dataLoss(str(where, ": trailing bytes after the zstd frame"));
        break;
      }
      if (produced == out.size()) {
        if (produced >= uncompressedSize) {
          // Output full: legal only if the frame has nothing more to give.
          char probe;
          ZSTD_outBuffer pb{&probe, 1, 0};
          size_t r2 = ZSTD_decompressStream(d, &pb, &ib);
          if (ZSTD_isError(r2) || pb.pos != 0 || r2 != 0) {
            return dataLoss(str(where, ": zstd data is larger than the declared ", uncompressedSize,
                                " bytes or damaged"));
          }
          break;
        }
        out.resize(nextCapacity(produced, uncompressedSize));
      } else if (ib.pos == ib.size) {
        return dataLoss(str(where, ": zstd data ends early (truncated frame)"));
      }
    }
    if (produced != uncompressedSize) {
      return dataLoss(
          str(where, ": decompressed to ", produced, " bytes, chunk says ", uncompressedSize));
    }
    out.resize(produced);
    return Status::ok();
  }
  if (codec == "lz4") {
    LZ4F_dctx* dctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&dctx, LZ4F_VERSION))) {
      return internalError("cannot create an lz4 context");
    }
    std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> guard(
        dctx, &LZ4F_freeDecompressionContext);
    size_t produced = 0;
    size_t consumed = 0;
    int stalled = 0;
    out.resizeForOverwrite(firstSize());
    for (;;) {
      size_t dstSize = out.size() - produced;
      size_t srcSize = in.size() - consumed;
      char probe;
      bool probing = dstSize == 0;
      size_t r = LZ4F_decompress(dctx, probing ? &probe : out.data() + produced,
                                 probing ? &(dstSize = 1) : &dstSize, in.data() + consumed,
                                 &srcSize, nullptr);
      if (LZ4F_isError(r)) {
        return dataLoss(str(where, ": lz4 decompression failed: ", LZ4F_getErrorName(r)));
      }
      if (probing && dstSize > 0) {
        return dataLoss(
            str(where, ": lz4 data is larger than the declared ", uncompressedSize, " bytes"));
      }
      if (!probing) produced += dstSize;
      consumed += srcSize;
      stalled = (srcSize == 0 && dstSize == 0) ? stalled + 1 : 0;
      if (stalled > 2) return dataLoss(str(where, ": lz4 data makes no progress (damaged)"));
      if (r == 0) {
        if (consumed != in.size())
          return dataLoss(str(where, ": trailing bytes after the lz4 frame"));
        break;
      }
      if (produced == out.size() && produced < uncompressedSize) {
        out.resize(nextCapacity(produced, uncompressedSize));
      } else if (consumed == in.size() && srcSize == 0 && dstSize == 0) {
        return dataLoss(str(where, ": lz4 data ends early (truncated frame)"));
      }
    }
    if (produced != uncompressedSize) {
      return dataLoss(
          str(where, ": decompressed to ", produced, " bytes, chunk says ", uncompressedSize));
    }
    out.resize(produced);
    return Status::ok();
  }
  return dataLoss(str(where, ": unknown compression '", codec, "'"));
}

}  // namespace modelcap::bag::internal
