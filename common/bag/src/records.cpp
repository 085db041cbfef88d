#include "modelcap/bag/records.hpp"

#include <cstring>

#include "modelcap/core/strings.hpp"

namespace modelcap::bag {

std::string opcodeName(uint8_t opcode) {
  static const char* const kNames[] = {
      "Invalid(0x00)", "Header",        "Footer",          "Schema",
      "Channel",       "Message",       "Chunk",           "MessageIndex",
      "ChunkIndex",    "Attachment",    "AttachmentIndex", "Statistics",
      "Metadata",      "MetadataIndex", "SummaryOffset",   "DataEnd"};
  if (opcode <= 0x0F) return kNames[opcode];
  char buf[32];
  std::snprintf(buf, sizeof buf, "Unknown(0x%02x)", opcode);
  return buf;
}

void putU16(std::string& out, uint16_t v) {
  char b[2] = {static_cast<char>(v), static_cast<char>(v >> 8)};
  out.append(b, 2);
}
void putU32(std::string& out, uint32_t v) {
  char b[4];
  for (int i = 0; i < 4; ++i) b[i] = static_cast<char>(v >> (8 * i));
  out.append(b, 4);
}
void putU64(std::string& out, uint64_t v) {
  char b[8];
  for (int i = 0; i < 8; ++i) b[i] = static_cast<char>(v >> (8 * i));
  out.append(b, 8);
}
uint64_t getU64(const char* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<uint8_t>(p[i]);
  return v;
}
uint32_t getU32(const char* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<uint8_t>(p[i]);
  return v;
}

namespace {

void putStr(std::string& out, std::string_view s) {
  putU32(out, static_cast<uint32_t>(s.size()));
  out.append(s);
}
void putStringMap(std::string& out, const StringMap& m) {
  std::string body;
  for (const auto& [k, v] : m) {
    putStr(body, k);
    putStr(body, v);
  }
  putStr(out, body);
}
template <typename V>
void putU16Map(std::string& out, const std::map<uint16_t, V>& m) {
  putU32(out, static_cast<uint32_t>(m.size() * (2 + sizeof(V))));
  for (const auto& [k, v] : m) {
    putU16(out, k);
    if constexpr (sizeof(V) == 8) {
      putU64(out, v);
    } else {
      putU32(out, v);
    }
  }
}

struct Content {
  std::string& out;
  void operator()(const Header& r) {
    putStr(out, r.profile);
    putStr(out, r.library);
  }
  void operator()(const Footer& r) {
    putU64(out, r.summaryStart);
    putU64(out, r.summaryOffsetStart);
    putU32(out, r.summaryCrc);
  }
  void operator()(const Schema& r) {
    putU16(out, r.id);
    putStr(out, r.name);
    putStr(out, r.encoding);
    putStr(out, r.data);
  }
  void operator()(const Channel& r) {
    putU16(out, r.id);
    putU16(out, r.schemaId);
    putStr(out, r.topic);
    putStr(out, r.messageEncoding);
    putStringMap(out, r.metadata);
  }
  void operator()(const Message& r) {
    putU16(out, r.channelId);
    putU32(out, r.sequence);
    putU64(out, r.logTime);
    putU64(out, r.publishTime);
    out.append(r.data);
  }
  void operator()(const Chunk& r) {
    putU64(out, r.messageStartTime);
    putU64(out, r.messageEndTime);
    putU64(out, r.uncompressedSize);
    putU32(out, r.uncompressedCrc);
    putStr(out, r.compression);
    putU64(out, r.records.size());
    out.append(r.records);
  }
  void operator()(const MessageIndex& r) {
    putU16(out, r.channelId);
    putU32(out, static_cast<uint32_t>(r.records.size() * 16));
    for (const auto& [t, o] : r.records) {
      putU64(out, t);
      putU64(out, o);
    }
  }
  void operator()(const ChunkIndex& r) {
    putU64(out, r.messageStartTime);
    putU64(out, r.messageEndTime);
    putU64(out, r.chunkStartOffset);
    putU64(out, r.chunkLength);
    putU16Map(out, r.messageIndexOffsets);
    putU64(out, r.messageIndexLength);
    putStr(out, r.compression);
    putU64(out, r.compressedSize);
    putU64(out, r.uncompressedSize);
  }
  void operator()(const Attachment& r) {
    putU64(out, r.logTime);
    putU64(out, r.createTime);
    putStr(out, r.name);
    putStr(out, r.mediaType);
    putU64(out, r.data.size());
    out.append(r.data);
    putU32(out, r.crc);
  }
  void operator()(const AttachmentIndex& r) {
    putU64(out, r.offset);
    putU64(out, r.length);
    putU64(out, r.logTime);
    putU64(out, r.createTime);
    putU64(out, r.dataSize);
    putStr(out, r.name);
    putStr(out, r.mediaType);
  }
  void operator()(const Statistics& r) {
    putU64(out, r.messageCount);
    putU16(out, r.schemaCount);
    putU32(out, r.channelCount);
    putU32(out, r.attachmentCount);
    putU32(out, r.metadataCount);
    putU32(out, r.chunkCount);
    putU64(out, r.messageStartTime);
    putU64(out, r.messageEndTime);
    putU16Map(out, r.channelMessageCounts);
  }
  void operator()(const Metadata& r) {
    putStr(out, r.name);
    putStringMap(out, r.metadata);
  }
  void operator()(const MetadataIndex& r) {
    putU64(out, r.offset);
    putU64(out, r.length);
    putStr(out, r.name);
  }
  void operator()(const SummaryOffset& r) {
    out.push_back(static_cast<char>(r.groupOpcode));
    putU64(out, r.groupStart);
    putU64(out, r.groupLength);
  }
  void operator()(const DataEnd& r) { putU32(out, r.dataSectionCrc); }
  void operator()(const UnknownRecord& r) { out.append(r.content); }
};

struct OpcodeOf {
  uint8_t operator()(const Header&) { return 0x01; }
  uint8_t operator()(const Footer&) { return 0x02; }
  uint8_t operator()(const Schema&) { return 0x03; }
  uint8_t operator()(const Channel&) { return 0x04; }
  uint8_t operator()(const Message&) { return 0x05; }
  uint8_t operator()(const Chunk&) { return 0x06; }
  uint8_t operator()(const MessageIndex&) { return 0x07; }
  uint8_t operator()(const ChunkIndex&) { return 0x08; }
  uint8_t operator()(const Attachment&) { return 0x09; }
  uint8_t operator()(const AttachmentIndex&) { return 0x0A; }
  uint8_t operator()(const Statistics&) { return 0x0B; }
  uint8_t operator()(const Metadata&) { return 0x0C; }
  uint8_t operator()(const MetadataIndex&) { return 0x0D; }
  uint8_t operator()(const SummaryOffset&) { return 0x0E; }
  uint8_t operator()(const DataEnd&) { return 0x0F; }
  uint8_t operator()(const UnknownRecord& r) { return r.opcode; }
};

// Bounds-checked reader over one record's content.
class Cursor {
 public:
  Cursor(std::string_view s, uint8_t opcode, uint64_t offset)
      : s_(s), opcode_(opcode), offset_(offset) {}
  bool failed() const { return !error_.isOk(); }
  Status status() const { return error_; }
  size_t left() const { return s_.size() - pos_; }

  bool need(size_t n, const char* field) {
    if (failed()) return false;
    if (n > left()) {
      error_ = dataLoss(str(opcodeName(opcode_), " record at offset ", offset_, ": field '", field,
                            "' needs ", n, " bytes, only ", left(), " left in the record"));
      return false;
    }
    return true;
  }
  uint8_t u8(const char* f) { return need(1, f) ? static_cast<uint8_t>(s_[pos_++]) : 0; }
  uint16_t u16(const char* f) {
    if (!need(2, f)) return 0;
    uint16_t v = static_cast<uint16_t>(static_cast<uint8_t>(s_[pos_]) |
                                       (static_cast<uint8_t>(s_[pos_ + 1]) << 8));
    pos_ += 2;
    return v;
  }
  uint32_t u32(const char* f) {
    if (!need(4, f)) return 0;
    uint32_t v = getU32(s_.data() + pos_);
    pos_ += 4;
    return v;
  }
  uint64_t u64(const char* f) {
    if (!need(8, f)) return 0;
    uint64_t v = getU64(s_.data() + pos_);
    pos_ += 8;
    return v;
  }
  std::string_view bytes(uint64_t n, const char* f) {
    if (!need(n, f)) return {};
    std::string_view v = s_.substr(pos_, static_cast<size_t>(n));
    pos_ += static_cast<size_t>(n);
    return v;
  }
  std::string str32(const char* f) {
    uint32_t n = u32(f);
    return std::string(bytes(n, f));
  }
  std::string_view rest() {
    std::string_view v = s_.substr(pos_);
    pos_ = s_.size();
    return v;
  }
  void fail(const std::string& what) {
    if (!failed())
      error_ = dataLoss(str(opcodeName(opcode_), " record at offset ", offset_, ": ", what));
  }
  StringMap stringMap(const char* f) {
    StringMap m;
    uint32_t n = u32(f);
    std::string_view body = bytes(n, f);
    if (failed()) return m;
    Cursor inner(body, opcode_, offset_);
    while (inner.left() > 0 && !inner.failed()) {
      std::string k = inner.str32(f);
      std::string v = inner.str32(f);
      if (!inner.failed()) m[std::move(k)] = std::move(v);
    }
    if (inner.failed()) error_ = inner.status();
    return m;
  }
  template <typename V>
  std::map<uint16_t, V> u16Map(const char* f) {
    std::map<uint16_t, V> m;
    uint32_t n = u32(f);
    std::string_view body = bytes(n, f);
    if (failed()) return m;
    constexpr size_t kEntry = 2 + sizeof(V);
    if (body.size() % kEntry != 0) {
      fail(str("field '", f, "' has ", body.size(), " bytes, not a multiple of ", kEntry));
      return m;
    }
    Cursor inner(body, opcode_, offset_);
    while (inner.left() > 0) {
      uint16_t k = inner.u16(f);
      V v = sizeof(V) == 8 ? static_cast<V>(inner.u64(f)) : static_cast<V>(inner.u32(f));
      m[k] = v;
    }
    return m;
  }

 private:
  std::string_view s_;
  size_t pos_ = 0;
  uint8_t opcode_;
  uint64_t offset_;
  Status error_;
};

}  // namespace

uint8_t opcodeOf(const Record& record) {
  return std::visit(OpcodeOf{}, record);
}

void appendRecordPrefix(std::string& out, uint8_t opcode, uint64_t contentLength) {
  out.push_back(static_cast<char>(opcode));
  putU64(out, contentLength);
}

void appendRecord(std::string& out, const Record& record, std::string_view padding) {
  const size_t start = out.size();
  out.push_back(static_cast<char>(opcodeOf(record)));
  putU64(out, 0);
  std::visit(Content{out}, record);
  out.append(padding);
  const uint64_t len = out.size() - start - kRecordPrefixSize;
  for (int i = 0; i < 8; ++i) out[start + 1 + i] = static_cast<char>(len >> (8 * i));
}

namespace {
MessageRef readMessage(Cursor& c) {
  MessageRef r;
  r.channelId = c.u16("channel_id");
  r.sequence = c.u32("sequence");
  r.logTime = c.u64("log_time");
  r.publishTime = c.u64("publish_time");
  if (!c.failed()) r.data = c.rest();
  return r;
}
ChunkRef readChunk(Cursor& c) {
  ChunkRef r;
  r.messageStartTime = c.u64("message_start_time");
  r.messageEndTime = c.u64("message_end_time");
  r.uncompressedSize = c.u64("uncompressed_size");
  r.uncompressedCrc = c.u32("uncompressed_crc");
  uint32_t n = c.u32("compression");
  r.compression = c.bytes(n, "compression");
  uint64_t m = c.u64("records");
  r.records = c.bytes(m, "records");
  return r;
}
}  // namespace

Result<MessageRef> parseMessageRef(std::string_view content, uint64_t fileOffset) {
  Cursor c(content, 0x05, fileOffset);
  MessageRef r = readMessage(c);
  if (c.failed()) return c.status();
  return r;
}

Result<ChunkRef> parseChunkRef(std::string_view content, uint64_t fileOffset) {
  Cursor c(content, 0x06, fileOffset);
  ChunkRef r = readChunk(c);
  if (c.failed()) return c.status();
  return r;
}

Result<Record> parseRecord(uint8_t opcode, std::string_view content, uint64_t fileOffset) {
  Cursor c(content, opcode, fileOffset);
  Record rec;
  switch (opcode) {
    case 0x01: {
      Header r;
      r.profile = c.str32("profile");
      r.library = c.str32("library");
      rec = std::move(r);
      break;
    }
    case 0x02: {
      Footer r;
      r.summaryStart = c.u64("summary_start");
      r.summaryOffsetStart = c.u64("summary_offset_start");
      r.summaryCrc = c.u32("summary_crc");
      rec = r;
      break;
    }
    case 0x03: {
      Schema r;
      r.id = c.u16("id");
      r.name = c.str32("name");
      r.encoding = c.str32("encoding");
      r.data = c.str32("data");
      rec = std::move(r);
      break;
    }
    case 0x04: {
      Channel r;
      r.id = c.u16("id");
      r.schemaId = c.u16("schema_id");
      r.topic = c.str32("topic");
      r.messageEncoding = c.str32("message_encoding");
      r.metadata = c.stringMap("metadata");
      rec = std::move(r);
      break;
    }
    case 0x05: {
      const MessageRef m = readMessage(c);
      rec = Message{m.channelId, m.sequence, m.logTime, m.publishTime, std::string(m.data)};
      break;
    }
    case 0x06: {
      const ChunkRef k = readChunk(c);
      rec = Chunk{k.messageStartTime, k.messageEndTime,           k.uncompressedSize,
                  k.uncompressedCrc,  std::string(k.compression), std::string(k.records)};
      break;
    }
    case 0x07: {
      MessageIndex r;
      r.channelId = c.u16("channel_id");
      uint32_t n = c.u32("records");
      std::string_view body = c.bytes(n, "records");
      if (!c.failed() && body.size() % 16 != 0) {
        c.fail(str("field 'records' has ", body.size(), " bytes, not a multiple of 16"));
      }
      if (!c.failed()) {
        r.records.reserve(body.size() / 16);
        for (size_t i = 0; i + 16 <= body.size(); i += 16) {
          r.records.emplace_back(getU64(body.data() + i), getU64(body.data() + i + 8));
        }
      }
      rec = std::move(r);
      break;
    }
    case 0x08: {
      ChunkIndex r;
      r.messageStartTime = c.u64("message_start_time");
      r.messageEndTime = c.u64("message_end_time");
      r.chunkStartOffset = c.u64("chunk_start_offset");
      r.chunkLength = c.u64("chunk_length");
      r.messageIndexOffsets = c.u16Map<uint64_t>("message_index_offsets");
      r.messageIndexLength = c.u64("message_index_length");
      r.compression = c.str32("compression");
      r.compressedSize = c.u64("compressed_size");
      r.uncompressedSize = c.u64("uncompressed_size");
      rec = std::move(r);
      break;
    }
    case 0x09: {
      Attachment r;
      r.logTime = c.u64("log_time");
      r.createTime = c.u64("create_time");
      r.name = c.str32("name");
      r.mediaType = c.str32("media_type");
      uint64_t n = c.u64("data");
      r.data = std::string(c.bytes(n, "data"));
      r.crc = c.u32("crc");
      rec = std::move(r);
      break;
    }
    case 0x0A: {
      AttachmentIndex r;
      r.offset = c.u64("offset");
      r.length = c.u64("length");
      r.logTime = c.u64("log_time");
      r.createTime = c.u64("create_time");
      r.dataSize = c.u64("data_size");
      r.name = c.str32("name");
      r.mediaType = c.str32("media_type");
      rec = std::move(r);
      break;
    }
    case 0x0B: {
      Statistics r;
      r.messageCount = c.u64("message_count");
      r.schemaCount = c.u16("schema_count");
      r.channelCount = c.u32("channel_count");
      r.attachmentCount = c.u32("attachment_count");
      r.metadataCount = c.u32("metadata_count");
      r.chunkCount = c.u32("chunk_count");
      r.messageStartTime = c.u64("message_start_time");
      r.messageEndTime = c.u64("message_end_time");
      r.channelMessageCounts = c.u16Map<uint64_t>("channel_message_counts");
      rec = std::move(r);
      break;
    }
    case 0x0C: {
      Metadata r;
      r.name = c.str32("name");
      r.metadata = c.stringMap("metadata");
      rec = std::move(r);
      break;
    }
    case 0x0D: {
      MetadataIndex r;
      r.offset = c.u64("offset");
      r.length = c.u64("length");
      r.name = c.str32("name");
      rec = std::move(r);
      break;
    }
    case 0x0E: {
      SummaryOffset r;
      r.groupOpcode = c.u8("group_opcode");
      r.groupStart = c.u64("group_start");
      r.groupLength = c.u64("group_length");
      rec = r;
      break;
    }
    case 0x0F: {
      DataEnd r;
      r.dataSectionCrc = c.u32("data_section_crc");
      rec = r;
      break;
    }
    case 0x00:
      return dataLoss(str("invalid opcode 0x00 at offset ", fileOffset));
    default: {
      UnknownRecord r;
      r.opcode = opcode;
      r.content = std::string(content);
      rec = std::move(r);
      break;
    }
  }
  if (c.failed()) return c.status();
  return rec;
}

}  // namespace modelcap::bag
