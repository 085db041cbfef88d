#include "modelcap/bag/writer.hpp"

#include <algorithm>
#include <cstring>

#include "compression.hpp"
#include "modelcap/bag/crc32.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::bag {

const char* compressionName(Compression c) {
  switch (c) {
    case Compression::kNone:
      return "";
    case Compression::kLz4:
      return "lz4";
    case Compression::kZstd:
      return "zstd";
  }
  return "";
}

Result<Compression> parseCompression(std::string_view name) {
  if (name.empty() || name == "none") return Compression::kNone;
  if (name == "lz4") return Compression::kLz4;
  if (name == "zstd") return Compression::kZstd;
  return invalidArgument(str("unknown compression '", name, "' (expected none, lz4 or zstd)"));
}

Status WriterOptions::validate() const {
  if (chunkSize == 0) return invalidArgument("chunkSize must be > 0");
  if (!(fsyncIntervalSec >= 0))
    return invalidArgument(str("fsync interval ", fsyncIntervalSec, " s must be >= 0"));
  if (compression == Compression::kZstd && (compressionLevel < -7 || compressionLevel > 22)) {
    return invalidArgument(str("zstd level ", compressionLevel, " is outside -7..22"));
  }
  if (compression == Compression::kLz4 && (compressionLevel < 0 || compressionLevel > 12)) {
    return invalidArgument(str("lz4 level ", compressionLevel, " is outside 0..12"));
  }
  return Status::ok();
}

namespace {

std::string splitPath(const std::string& base, int index) {
  std::string stem = base;
  std::string ext;
  size_t slash = base.find_last_of('/');
  size_t dot = base.find_last_of('.');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) {
    stem = base.substr(0, dot);
    ext = base.substr(dot);
  }
  return str(stem, "_", index, ext);
}

constexpr size_t kMessageHeader = kRecordPrefixSize + 2 + 4 + 8 + 8;

void appendMessageHeader(std::string& out, uint16_t channelId, uint32_t sequence, uint64_t logTime,
                         uint64_t publishTime, uint64_t dataSize) {
  appendRecordPrefix(out, 0x05, 22 + dataSize);
  putU16(out, channelId);
  putU32(out, sequence);
  putU64(out, logTime);
  putU64(out, publishTime);
}

}  // namespace

Result<std::unique_ptr<McapWriter>> McapWriter::open(const std::string& path,
                                                     WriterOptions options) {
  MC_RETURN_IF_ERROR(options.validate());
  std::unique_ptr<ByteSink> sink;
  if (options.splitBytes > 0 && !options.openSplit) {
    options.openSplit = [path](int index) -> Result<std::unique_ptr<ByteSink>> {
      auto s = FileSink::open(splitPath(path, index));
      if (!s) return s.status();
      return std::unique_ptr<ByteSink>(std::move(s).value());
    };
  } else if (options.splitBytes == 0) {
    auto s = FileSink::open(path);
    if (!s) return s.status();
    sink = std::move(s).value();
  }
  auto w = open(std::move(sink), std::move(options));
  if (!w) return w.status();
  if (w.value()->options_.splitBytes == 0)
    w.value()->files_ = {path};
  else
    w.value()->files_ = {splitPath(path, 0)};
  w.value()->basePath_ = path;
  return w;
}

Result<std::unique_ptr<McapWriter>> McapWriter::open(std::unique_ptr<ByteSink> sink,
                                                     WriterOptions options) {
  MC_RETURN_IF_ERROR(options.validate());
  std::unique_ptr<McapWriter> w(new McapWriter());
  w->options_ = std::move(options);
  if (w->options_.splitBytes > 0 && w->options_.openSplit) {
    auto s = w->options_.openSplit(0);
    if (!s) return s.status();
    sink = std::move(s).value();
  }
  if (!sink) return invalidArgument("McapWriter needs a sink");
  w->sink_ = std::move(sink);
  w->files_ = {"sink#0"};
  MC_RETURN_IF_ERROR(w->startFile());
  return w;
}

McapWriter::~McapWriter() {
  if (!closed_) (void)close();
}

Status McapWriter::emit(std::string_view bytes) {
  if (options_.crcs) dataCrc_ = crc32Update(dataCrc_, bytes.data(), bytes.size());
  return emitRaw(bytes);
}

// Like emit() but with the CRC of `bytes` already known (combined, not recomputed).
Status McapWriter::emitWithCrc(std::string_view bytes, uint32_t crc) {
  if (options_.crcs) dataCrc_ = crc32Combine(dataCrc_, crc, bytes.size());
  return emitRaw(bytes);
}

// Writes without touching the data-section CRC (Data End and the summary).
Status McapWriter::emitRaw(std::string_view bytes) {
  if (!failed_.isOk()) return failed_;
  Status s = sink_->write(bytes.data(), bytes.size());
  if (!s.isOk()) {
    failed_ = s;
    return s;
  }
  position_ += bytes.size();
  return Status::ok();
}

Status McapWriter::startFile() {
  position_ = 0;
  dataCrc_ = 0;
  stats_ = Statistics{};
  chunkIndexes_.clear();
  attachmentIndexes_.clear();
  metadataIndexes_.clear();
  current_ = WriteSummary{};
  std::string head(kMagic, kMagicSize);
  appendRecord(head, Header{options_.profile, options_.library});
  for (const auto& s : schemas_) appendRecord(head, s);
  for (const auto& c : channels_) appendRecord(head, c);
  stats_.schemaCount = static_cast<uint16_t>(schemas_.size());
  stats_.channelCount = static_cast<uint32_t>(channels_.size());
  return emit(head);
}

Result<uint16_t> McapWriter::addSchema(std::string_view name, std::string_view encoding,
                                       std::string_view data) {
  if (closed_) return failedPrecondition("addSchema after close");
  for (const auto& s : schemas_) {
    if (s.name == name && s.encoding == encoding && s.data == data) return s.id;
  }
  if (schemas_.size() >= 0xFFFF) return invalidArgument("too many schemas (65535)");
  Schema s{static_cast<uint16_t>(schemas_.size() + 1), std::string(name), std::string(encoding),
           std::string(data)};
  std::string rec;
  appendRecord(rec, s);
  MC_RETURN_IF_ERROR(emit(rec));
  schemas_.push_back(std::move(s));
  stats_.schemaCount = static_cast<uint16_t>(schemas_.size());
  return schemas_.back().id;
}

Result<uint16_t> McapWriter::addChannel(std::string_view topic, uint16_t schemaId,
                                        std::string_view messageEncoding,
                                        const StringMap& metadata) {
  if (closed_) return failedPrecondition("addChannel after close");
  if (schemaId > schemas_.size()) return invalidArgument(str("unknown schema id ", schemaId));
  for (const auto& c : channels_) {
    if (c.topic == topic) {
      if (c.schemaId == schemaId && c.messageEncoding == messageEncoding &&
          c.metadata == metadata) {
        return c.id;
      }
      return invalidArgument(str("topic '", topic, "' already has a different channel"));
    }
  }
  if (channels_.size() >= 0xFFFE) return invalidArgument("too many channels");
  Channel c{static_cast<uint16_t>(channels_.size() + 1), schemaId, std::string(topic),
            std::string(messageEncoding), metadata};
  std::string rec;
  appendRecord(rec, c);
  MC_RETURN_IF_ERROR(emit(rec));
  channels_.push_back(std::move(c));
  stats_.channelCount = static_cast<uint32_t>(channels_.size());
  return channels_.back().id;
}

Result<uint16_t> McapWriter::addProtobufTopic(std::string_view topic, std::string_view typeName,
                                              std::string_view descriptorSet) {
  auto schema = addSchema(typeName, "protobuf", descriptorSet);
  if (!schema) return schema.status();
  return addChannel(topic, *schema, "protobuf");
}

void McapWriter::noteMessage(uint16_t channelId, uint64_t logTime) {
  if (stats_.messageCount == 0) {
    stats_.messageStartTime = stats_.messageEndTime = logTime;
  } else {
    stats_.messageStartTime = std::min(stats_.messageStartTime, logTime);
    stats_.messageEndTime = std::max(stats_.messageEndTime, logTime);
  }
  ++stats_.messageCount;
  ++stats_.channelMessageCounts[channelId];
  ++current_.messages;
  if (!chunkHasMessages_) {
    chunkStart_ = chunkEnd_ = logTime;
    chunkHasMessages_ = true;
  } else {
    chunkStart_ = std::min(chunkStart_, logTime);
    chunkEnd_ = std::max(chunkEnd_, logTime);
  }
}

Status McapWriter::write(uint16_t channelId, uint32_t sequence, uint64_t logTimeNs,
                         uint64_t publishTimeNs, std::string_view bytes) {
  if (closed_) return failedPrecondition("write after close");
  if (!failed_.isOk()) return failed_;
  if (channelId == 0 || channelId > channels_.size()) {
    return invalidArgument(str("unknown channel id ", channelId));
  }
  if (options_.splitBytes > 0 && chunkRecords_.empty() && position_ >= options_.splitBytes) {
    MC_RETURN_IF_ERROR(finishFile());
    ++fileIndex_;
    auto s = options_.openSplit(fileIndex_);
    if (!s) return failed_ = s.status();
    sink_ = std::move(s).value();
    files_.push_back(basePath_.empty() ? str("sink#", fileIndex_)
                                       : splitPath(basePath_, fileIndex_));
    MC_RETURN_IF_ERROR(startFile());
  }
  if (options_.compression == Compression::kNone && bytes.size() >= options_.chunkSize) {
    MC_RETURN_IF_ERROR(closeChunk());
    return writeBigMessage(channelId, sequence, logTimeNs, publishTimeNs, bytes);
  }
  const uint64_t offset = chunkRecords_.size();
  appendMessageHeader(chunkRecords_, channelId, sequence, logTimeNs, publishTimeNs, bytes.size());
  chunkRecords_.append(bytes);
  noteMessage(channelId, logTimeNs);
  chunkIndex_[channelId].emplace_back(logTimeNs, offset);
  if (chunkRecords_.size() >= options_.chunkSize) return closeChunk();
  return Status::ok();
}

namespace {
void appendChunkHeader(std::string& out, uint64_t start, uint64_t end, uint64_t uncompressedSize,
                       uint32_t crc, std::string_view compression, uint64_t recordsSize) {
  const uint64_t content = 8 + 8 + 8 + 4 + 4 + compression.size() + 8 + recordsSize;
  appendRecordPrefix(out, 0x06, content);
  putU64(out, start);
  putU64(out, end);
  putU64(out, uncompressedSize);
  putU32(out, crc);
  putU32(out, static_cast<uint32_t>(compression.size()));
  out.append(compression);
  putU64(out, recordsSize);
}
}  // namespace

Status McapWriter::writeBigMessage(uint16_t channelId, uint32_t sequence, uint64_t logTime,
                                   uint64_t publishTime, std::string_view bytes) {
  std::string head;
  appendMessageHeader(head, channelId, sequence, logTime, publishTime, bytes.size());
  uint32_t headCrc = 0;
  uint32_t bodyCrc = 0;
  uint32_t recordsCrc = 0;
  if (options_.crcs) {
    headCrc = crc32(head);
    bodyCrc = crc32(bytes);
    recordsCrc = crc32Combine(headCrc, bodyCrc, bytes.size());
  }
  noteMessage(channelId, logTime);
  const uint64_t recordsSize = head.size() + bytes.size();
  ChunkIndex ci;
  ci.messageStartTime = logTime;
  ci.messageEndTime = logTime;
  ci.chunkStartOffset = position_;
  std::string chunkHead;
  appendChunkHeader(chunkHead, logTime, logTime, recordsSize, recordsCrc, "", recordsSize);
  ci.chunkLength = chunkHead.size() + recordsSize;
  MC_RETURN_IF_ERROR(emit(chunkHead));
  MC_RETURN_IF_ERROR(emitWithCrc(head, headCrc));
  MC_RETURN_IF_ERROR(emitWithCrc(bytes, bodyCrc));
  MessageIndex mi{channelId, {{logTime, 0}}};
  std::string idx;
  ci.messageIndexOffsets[channelId] = position_;
  appendRecord(idx, mi);
  ci.messageIndexLength = idx.size();
  ci.compressedSize = recordsSize;
  ci.uncompressedSize = recordsSize;
  MC_RETURN_IF_ERROR(emit(idx));
  chunkIndexes_.push_back(std::move(ci));
  ++stats_.chunkCount;
  ++current_.chunks;
  chunkHasMessages_ = false;
  return Status::ok();
}

Status McapWriter::closeChunk() {
  if (chunkRecords_.empty()) return Status::ok();
  const uint32_t crc = options_.crcs ? crc32(chunkRecords_) : 0;
  const char* codec = compressionName(options_.compression);
  std::string_view payload = chunkRecords_;
  if (options_.compression != Compression::kNone) {
    Status s = internal::compress(codec, options_.compressionLevel, chunkRecords_, compressed_);
    if (!s.isOk()) return failed_ = s;
    payload = compressed_;
  }
  ChunkIndex ci;
  ci.messageStartTime = chunkHasMessages_ ? chunkStart_ : 0;
  ci.messageEndTime = chunkHasMessages_ ? chunkEnd_ : 0;
  ci.chunkStartOffset = position_;
  ci.compression = codec;
  ci.compressedSize = payload.size();
  ci.uncompressedSize = chunkRecords_.size();
  scratch_.clear();
  appendChunkHeader(scratch_, ci.messageStartTime, ci.messageEndTime, chunkRecords_.size(), crc,
                    codec, payload.size());
  ci.chunkLength = scratch_.size() + payload.size();
  MC_RETURN_IF_ERROR(emit(scratch_));
  if (options_.compression == Compression::kNone && options_.crcs) {
    MC_RETURN_IF_ERROR(emitWithCrc(payload, crc));
  } else {
    MC_RETURN_IF_ERROR(emit(payload));
  }
  scratch_.clear();
  uint64_t indexStart = position_;
  for (auto& [channel, entries] : chunkIndex_) {
    std::stable_sort(entries.begin(), entries.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    ci.messageIndexOffsets[channel] = indexStart + scratch_.size();
    MessageIndex mi{channel, std::move(entries)};
    appendRecord(scratch_, mi);
  }
  ci.messageIndexLength = scratch_.size();
  MC_RETURN_IF_ERROR(emit(scratch_));
  chunkIndexes_.push_back(std::move(ci));
  chunkIndex_.clear();
  chunkRecords_.clear();
  chunkHasMessages_ = false;
  ++stats_.chunkCount;
  ++current_.chunks;
  if (chunkRecords_.capacity() > 4 * options_.chunkSize + (16u << 20))
    chunkRecords_.shrink_to_fit();
  if (options_.fsyncIntervalSec > 0) {
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - lastSync_).count() >= options_.fsyncIntervalSec) {
      lastSync_ = now;
      if (Status s = sink_->sync(); !s.isOk()) return failed_ = s;
    }
  }
  return Status::ok();
}

Status McapWriter::addAttachment(const Attachment& attachment) {
  if (closed_) return failedPrecondition("addAttachment after close");
  MC_RETURN_IF_ERROR(closeChunk());
  Attachment a = attachment;
  std::string rec;
  appendRecord(rec, a);
  if (options_.crcs) {
    // The CRC covers every field before it: the content minus its own 4 bytes.
    uint32_t crc =
        crc32(std::string_view(rec).substr(kRecordPrefixSize, rec.size() - kRecordPrefixSize - 4));
    for (int i = 0; i < 4; ++i) rec[rec.size() - 4 + i] = static_cast<char>(crc >> (8 * i));
  }
  AttachmentIndex ai{position_,     rec.size(), a.logTime,  a.createTime,
                     a.data.size(), a.name,     a.mediaType};
  MC_RETURN_IF_ERROR(emit(rec));
  attachmentIndexes_.push_back(std::move(ai));
  ++stats_.attachmentCount;
  ++current_.attachments;
  return Status::ok();
}

Status McapWriter::addMetadata(const Metadata& metadata) {
  if (closed_) return failedPrecondition("addMetadata after close");
  MC_RETURN_IF_ERROR(closeChunk());
  std::string rec;
  appendRecord(rec, metadata);
  MetadataIndex mi{position_, rec.size(), metadata.name};
  MC_RETURN_IF_ERROR(emit(rec));
  metadataIndexes_.push_back(std::move(mi));
  ++stats_.metadataCount;
  ++current_.metadata;
  return Status::ok();
}

Status McapWriter::flush() {
  if (closed_) return failedPrecondition("flush after close");
  MC_RETURN_IF_ERROR(closeChunk());
  return sink_->flush();
}

Status McapWriter::finishFile() {
  MC_RETURN_IF_ERROR(closeChunk());
  std::string rec;
  appendRecord(rec, DataEnd{options_.crcs ? dataCrc_ : 0});
  MC_RETURN_IF_ERROR(emitRaw(rec));
  const uint64_t summaryStart = position_;
  std::string summary;
  std::vector<SummaryOffset> offsets;
  auto group = [&](uint8_t opcode, auto&& fill) {
    const size_t begin = summary.size();
    fill();
    if (summary.size() > begin) {
      offsets.push_back({opcode, summaryStart + begin, summary.size() - begin});
    }
  };
  group(0x03, [&] {
    for (const auto& s : schemas_) appendRecord(summary, s);
  });
  group(0x04, [&] {
    for (const auto& c : channels_) appendRecord(summary, c);
  });
  group(0x0B, [&] { appendRecord(summary, stats_); });
  group(0x08, [&] {
    for (const auto& c : chunkIndexes_) appendRecord(summary, c);
  });
  group(0x0A, [&] {
    for (const auto& a : attachmentIndexes_) appendRecord(summary, a);
  });
  group(0x0D, [&] {
    for (const auto& m : metadataIndexes_) appendRecord(summary, m);
  });
  const uint64_t summaryOffsetStart = summaryStart + summary.size();
  for (const auto& o : offsets) appendRecord(summary, o);
  appendRecordPrefix(summary, 0x02, 20);
  putU64(summary, summaryStart);
  putU64(summary, summaryOffsetStart);
  putU32(summary, options_.crcs ? crc32(summary) : 0);
  summary.append(kMagic, kMagicSize);
  MC_RETURN_IF_ERROR(emitRaw(summary));
  current_.schemas = schemas_.size();
  current_.channels = channels_.size();
  current_.bytes = position_;
  if (options_.fsyncIntervalSec > 0) {
    if (Status s = sink_->sync(); !s.isOk()) return failed_ = s;
  }
  Status s = sink_->close();
  if (!s.isOk()) failed_ = s;
  return s;
}

Status McapWriter::close() {
  if (closed_) return failedPrecondition("close called twice");
  closed_ = true;
  if (!failed_.isOk()) {
    (void)sink_->close();
    return failed_;
  }
  return finishFile();
}

}  // namespace modelcap::bag
