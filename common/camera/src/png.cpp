#include "modelcap/camera/png.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

void putBigEndian32(std::string& out, uint32_t v) {
  const char b[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                     static_cast<char>(v >> 8), static_cast<char>(v)};
  out.append(b, 4);
}

// One chunk: length, type, data, CRC-32 of type and data.
void putChunk(std::string& out, const char type[4], const unsigned char* data, size_t size) {
  putBigEndian32(out, static_cast<uint32_t>(size));
  const size_t typeAt = out.size();
  out.append(type, 4);
  if (size) out.append(reinterpret_cast<const char*>(data), size);
  const auto* crcFrom = reinterpret_cast<const Bytef*>(out.data() + typeAt);
  putBigEndian32(out, static_cast<uint32_t>(crc32(0L, crcFrom, static_cast<uInt>(4 + size))));
}

}  // namespace

Result<std::string> encodeMapPng(const cv::Mat& map, int level) {
  if (map.empty() || map.type() != CV_8UC1) {
    return invalidArgument("encodeMapPng: the map must be a non-empty 8-bit single-channel image");
  }
  if (level < 0 || level > 9) {
    return invalidArgument(str("encodeMapPng: zlib level ", level, " is not in 0..9"));
  }
  const size_t w = static_cast<size_t>(map.cols), h = static_cast<size_t>(map.rows);
  // The smallest exact form: a mask (0 and 255 only) as 1-bit greyscale, which readers
  // expand to 0 and 255; labels up to 15 as 4-bit indices into a palette of greys (i, i, i),
  // which greyscale readers turn back into i and index readers (PIL's "P" mode) read as i;
  // anything else as 8-bit greyscale.
  int hi = 0;
  bool binary = true;
  for (size_t y = 0; y < h; ++y) {
    const uint8_t* in = map.ptr<uint8_t>(static_cast<int>(y));
    uint8_t rowMax = 0;
    bool rowBinary = true;
    for (size_t x = 0; x < w; ++x) {
      rowMax = std::max(rowMax, in[x]);
      rowBinary &= in[x] == 0 || in[x] == 255;
    }
    hi = std::max<int>(hi, rowMax);
    binary &= rowBinary;
  }
  const int bits = binary ? 1 : hi <= 15 ? 4 : 8;
  const size_t rowBytes = (w * static_cast<size_t>(bits) + 7) / 8;
  // The buffers and the deflate state live on with the thread: a fresh 300 KB buffer per
  // frame costs more in page faults than the deflating does.
  struct Scratch {
    std::vector<uint8_t> raw, packed;
    z_stream z{};
    int level = -1;
    ~Scratch() {
      if (level >= 0) deflateEnd(&z);
    }
  };
  thread_local Scratch scratch;
  std::vector<uint8_t>& raw = scratch.raw;
  // Scanlines, each led by filter type 0 (None).
  raw.assign(h * (rowBytes + 1), 0);
  for (size_t y = 0; y < h; ++y) {
    const uint8_t* in = map.ptr<uint8_t>(static_cast<int>(y));
    uint8_t* out = &raw[y * (rowBytes + 1) + 1];
    if (bits == 8) {
      std::memcpy(out, in, w);
    } else if (bits == 4) {
      for (size_t x = 0; x + 1 < w; x += 2)
        out[x >> 1] = static_cast<uint8_t>(in[x] << 4 | in[x + 1]);
      if (w & 1) out[w >> 1] = static_cast<uint8_t>(in[w - 1] << 4);
    } else {
      for (size_t x = 0; x < w; ++x)
        if (in[x]) out[x >> 3] |= static_cast<uint8_t>(0x80u >> (x & 7));
    }
  }
  // Run-length matches only (Z_RLE): a map is long runs of one value, which RLE finds at a
  // fraction of the cost of deflate's hash chains, into a stream of about the same size.
  z_stream& z = scratch.z;
  if (scratch.level != level) {
    if (scratch.level >= 0) deflateEnd(&z);
    z = z_stream{};
    scratch.level = -1;
    if (deflateInit2(&z, level, Z_DEFLATED, 15, 8, Z_RLE) != Z_OK) {
      return internalError("encodeMapPng: zlib could not start");
    }
    scratch.level = level;
  } else if (deflateReset(&z) != Z_OK) {
    return internalError("encodeMapPng: zlib could not start");
  }
  std::vector<uint8_t>& packed = scratch.packed;
  packed.resize(deflateBound(&z, static_cast<uLong>(raw.size())));
  z.next_in = raw.data();
  z.avail_in = static_cast<uInt>(raw.size());
  z.next_out = packed.data();
  z.avail_out = static_cast<uInt>(packed.size());
  const int done = deflate(&z, Z_FINISH);
  const size_t packedSize = z.total_out;
  if (done != Z_STREAM_END) return internalError("encodeMapPng: zlib could not deflate the map");
  std::string out;
  out.reserve(packedSize + 64);
  out.append("\x89PNG\r\n\x1a\n", 8);
  unsigned char ihdr[13];
  const uint32_t dims[2] = {static_cast<uint32_t>(w), static_cast<uint32_t>(h)};
  for (int i = 0; i < 2; ++i)
    for (int b = 0; b < 4; ++b)
      ihdr[i * 4 + b] = static_cast<unsigned char>(dims[i] >> (24 - 8 * b));
  ihdr[8] = static_cast<unsigned char>(bits);
  ihdr[9] = bits == 4 ? 3 : 0;  // palette indices, or greyscale
  ihdr[10] = 0;                 // deflate
  ihdr[11] = 0;                 // adaptive filtering (each row says its filter: all None here)
  ihdr[12] = 0;                 // not interlaced
  putChunk(out, "IHDR", ihdr, sizeof ihdr);
  if (bits == 4) {
    unsigned char greys[16 * 3];
    for (int i = 0; i < 16 * 3; ++i) greys[i] = static_cast<unsigned char>(i / 3);
    putChunk(out, "PLTE", greys, sizeof greys);
  }
  putChunk(out, "IDAT", reinterpret_cast<const unsigned char*>(packed.data()), packedSize);
  putChunk(out, "IEND", nullptr, 0);
  return out;
}

}  // namespace modelcap
