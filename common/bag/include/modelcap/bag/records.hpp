// MCAP records (specification: foxglove/mcap docs/specification, version 0) as plain structs,
// with a serializer and a bounds-checked parser. Every byte field is a std::string.
// Time values are nanoseconds on whatever epoch the writer chose (modelcap: Unix epoch).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap::bag {

// The 8 bytes at the start and the end of every MCAP file: 0x89 "MCAP0\r\n".
inline constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr size_t kMagicSize = 8;
inline constexpr size_t kRecordPrefixSize = 9;  // opcode (1) + content length (8)
inline constexpr size_t kFooterRecordSize = kRecordPrefixSize + 20;

enum class Opcode : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// "Chunk", "Message", ... or "Unknown(0x42)".
std::string opcodeName(uint8_t opcode);

using StringMap = std::map<std::string, std::string>;

struct Header {
  std::string profile;  // "" or a well-known profile ("ros1", "ros2"); custom ones "x-..."
  std::string library;  // free text naming the writer
};
struct Footer {
  uint64_t summaryStart = 0;        // file offset of the summary section, 0 = none
  uint64_t summaryOffsetStart = 0;  // file offset of the summary offset section, 0 = none
  uint32_t summaryCrc = 0;          // CRC of summary start .. footer's summaryOffsetStart, 0 = none
};
struct Schema {
  uint16_t id = 0;       // never 0
  std::string name;      // e.g. the full Protobuf type name "modelcap.msgs.Image"
  std::string encoding;  // "protobuf" (data = serialized FileDescriptorSet), "" = none
  std::string data;
  bool operator==(const Schema&) const = default;
};
struct Channel {
  uint16_t id = 0;
  uint16_t schemaId = 0;  // 0 = schemaless
  std::string topic;
  std::string messageEncoding;  // "protobuf" for the Protobuf profile
  StringMap metadata;
  bool operator==(const Channel&) const = default;
};
struct Message {
  uint16_t channelId = 0;
  uint32_t sequence = 0;
  uint64_t logTime = 0;      // ns, when it was recorded
  uint64_t publishTime = 0;  // ns, when it was published
  std::string data;
};
struct Chunk {
  uint64_t messageStartTime = 0;
  uint64_t messageEndTime = 0;
  uint64_t uncompressedSize = 0;
  uint32_t uncompressedCrc = 0;  // 0 = not checked
  std::string compression;       // "", "zstd", "lz4"
  std::string records;           // compressed record bytes
};
struct MessageIndex {
  uint16_t channelId = 0;
  std::vector<std::pair<uint64_t, uint64_t>> records;  // (logTime, offset in uncompressed chunk)
};
struct ChunkIndex {
  uint64_t messageStartTime = 0;
  uint64_t messageEndTime = 0;
  uint64_t chunkStartOffset = 0;                     // file offset of the Chunk record
  uint64_t chunkLength = 0;                          // whole record, prefix included
  std::map<uint16_t, uint64_t> messageIndexOffsets;  // channel -> file offset of its index
  uint64_t messageIndexLength = 0;
  std::string compression;
  uint64_t compressedSize = 0;
  uint64_t uncompressedSize = 0;
};
struct Attachment {
  uint64_t logTime = 0;
  uint64_t createTime = 0;
  std::string name;
  std::string mediaType;
  std::string data;
  uint32_t crc = 0;  // CRC of every preceding field; 0 = not checked
};
struct AttachmentIndex {
  uint64_t offset = 0;
  uint64_t length = 0;
  uint64_t logTime = 0;
  uint64_t createTime = 0;
  uint64_t dataSize = 0;
  std::string name;
  std::string mediaType;
};
struct Statistics {
  uint64_t messageCount = 0;
  uint16_t schemaCount = 0;
  uint32_t channelCount = 0;
  uint32_t attachmentCount = 0;
  uint32_t metadataCount = 0;
  uint32_t chunkCount = 0;
  uint64_t messageStartTime = 0;
  uint64_t messageEndTime = 0;
  std::map<uint16_t, uint64_t> channelMessageCounts;
};
struct Metadata {
  std::string name;
  StringMap metadata;
};
struct MetadataIndex {
  uint64_t offset = 0;
  uint64_t length = 0;
  std::string name;
};
struct SummaryOffset {
  uint8_t groupOpcode = 0;
  uint64_t groupStart = 0;
  uint64_t groupLength = 0;
};
struct DataEnd {
  uint32_t dataSectionCrc = 0;  // CRC of every byte before the Data End record, 0 = none
};
// A record with an opcode this library does not know (0x80-0xFF are for extensions).
struct UnknownRecord {
  uint8_t opcode = 0;
  std::string content;
};

using Record = std::variant<Header, Footer, Schema, Channel, Message, Chunk, MessageIndex,
                            ChunkIndex, Attachment, AttachmentIndex, Statistics, Metadata,
                            MetadataIndex, SummaryOffset, DataEnd, UnknownRecord>;

uint8_t opcodeOf(const Record& record);

// Appends <opcode><u64 length><content> to out. `padding` is appended to the content
// (readers must ignore trailing bytes; used to test that they do).
void appendRecord(std::string& out, const Record& record, std::string_view padding = {});

// Writes the 9-byte record prefix.
void appendRecordPrefix(std::string& out, uint8_t opcode, uint64_t contentLength);

// Parses one record's content. `fileOffset` is only used in error messages. Trailing bytes
// beyond the known fields are ignored, as the specification requires (except for Message,
// whose data runs to the end). Errors are kDataLoss and name the record kind and offset.
Result<Record> parseRecord(uint8_t opcode, std::string_view content, uint64_t fileOffset);

// Zero-copy views of the two records that carry bulk data, for readers that walk a buffer
// in place: `data` / `records` / `compression` point into the parsed content and live as
// long as it does. Same checks and error messages as parseRecord().
struct MessageRef {
  uint16_t channelId = 0;
  uint32_t sequence = 0;
  uint64_t logTime = 0;
  uint64_t publishTime = 0;
  std::string_view data;
};
struct ChunkRef {
  uint64_t messageStartTime = 0;
  uint64_t messageEndTime = 0;
  uint64_t uncompressedSize = 0;
  uint32_t uncompressedCrc = 0;
  std::string_view compression;
  std::string_view records;
};
Result<MessageRef> parseMessageRef(std::string_view content, uint64_t fileOffset);
Result<ChunkRef> parseChunkRef(std::string_view content, uint64_t fileOffset);

// Little-endian helpers.
void putU16(std::string& out, uint16_t v);
void putU32(std::string& out, uint32_t v);
void putU64(std::string& out, uint64_t v);
uint64_t getU64(const char* p);
uint32_t getU32(const char* p);

}  // namespace modelcap::bag
