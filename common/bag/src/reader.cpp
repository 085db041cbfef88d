#include "modelcap/bag/reader.hpp"

#include <algorithm>
#include <cstring>
#include <queue>

#include "compression.hpp"
#include "modelcap/bag/crc32.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::bag {

namespace {

std::string at(uint8_t opcode, uint64_t offset) {
  return str(opcodeName(opcode), " record at offset ", offset);
}

// Checks the framing of the records inside an uncompressed chunk.
Status checkChunkFraming(std::string_view data, uint64_t chunkOffset) {
  size_t p = 0;
  while (p < data.size()) {
    if (data.size() - p < kRecordPrefixSize) {
      return dataLoss(str("Chunk record at offset ", chunkOffset, ": truncated record header at ",
                          p, " in its records (", data.size() - p, " bytes left)"));
    }
    const uint8_t op = static_cast<uint8_t>(data[p]);
    const uint64_t len = getU64(data.data() + p + 1);
    if (len > data.size() - p - kRecordPrefixSize) {
      return dataLoss(str("Chunk record at offset ", chunkOffset, ": ", opcodeName(op),
                          " record at ", p, " in its records claims ", len, " bytes, only ",
                          data.size() - p - kRecordPrefixSize, " left"));
    }
    if (op == 0x06 || op == 0x00) {
      return dataLoss(str("Chunk record at offset ", chunkOffset, ": ", opcodeName(op),
                          " record at ", p, " is not allowed inside a chunk"));
    }
    p += kRecordPrefixSize + static_cast<size_t>(len);
  }
  return Status::ok();
}

// Checks a chunk and finds its uncompressed records: `records` = chunk.records itself when
// the chunk is uncompressed (no copy), else the bytes decompressed into `out`.
Status expandChunk(const ChunkRef& chunk, uint64_t offset, bool checkCrc, uint64_t maxBytes,
                   ByteBuffer& out, std::string_view& records) {
  if (chunk.uncompressedSize > maxBytes) {
    return dataLoss(str("Chunk record at offset ", offset, ": uncompressed size ",
                        chunk.uncompressedSize, " is beyond the limit of ", maxBytes, " bytes"));
  }
  if (chunk.compression.empty()) {
    if (chunk.records.size() != chunk.uncompressedSize) {
      return dataLoss(str("Chunk record at offset ", offset, ": uncompressed chunk holds ",
                          chunk.records.size(), " bytes but declares ", chunk.uncompressedSize));
    }
    records = chunk.records;
  } else {
    MC_RETURN_IF_ERROR(internal::decompress(chunk.compression, chunk.records,
                                            chunk.uncompressedSize, out,
                                            str("Chunk record at offset ", offset)));
    records = out.view();
  }
  if (checkCrc && chunk.uncompressedCrc != 0) {
    const uint32_t crc = crc32(records);
    if (crc != chunk.uncompressedCrc) {
      return dataLoss(str("Chunk record at offset ", offset, ": CRC mismatch (stored ",
                          chunk.uncompressedCrc, ", computed ", crc, ")"));
    }
  }
  return checkChunkFraming(records, offset);
}

// Sets `rec` to the message, reusing the payload string of a Message already in it.
void assignMessage(Record& rec, const MessageRef& m) {
  if (auto* msg = std::get_if<Message>(&rec)) {
    msg->channelId = m.channelId;
    msg->sequence = m.sequence;
    msg->logTime = m.logTime;
    msg->publishTime = m.publishTime;
    msg->data.assign(m.data);
  } else {
    rec = Message{m.channelId, m.sequence, m.logTime, m.publishTime, std::string(m.data)};
  }
}

uint64_t attachmentFieldsLength(const Attachment& a) {
  return 8 + 8 + 4 + a.name.size() + 4 + a.mediaType.size() + 8 + a.data.size();
}

}  // namespace

// ---------------------------------------------------------------- StreamReader

StreamReader::StreamReader(const ByteSource& source, StreamOptions options)
    : src_(source), opt_(options) {}

Result<bool> StreamReader::next(StreamRecord& out) {
  canContinue_ = false;
  if (inChunk_) {
    if (chunkPos_ < chunkData_.size()) {
      // Framing was checked when the chunk was opened.
      const uint8_t op = static_cast<uint8_t>(chunkData_[chunkPos_]);
      const uint64_t len = getU64(chunkData_.data() + chunkPos_ + 1);
      std::string_view content(chunkData_.data() + chunkPos_ + kRecordPrefixSize,
                               static_cast<size_t>(len));
      const uint64_t inner = chunkPos_;
      chunkPos_ += kRecordPrefixSize + static_cast<size_t>(len);
      Status bad;
      if (op == 0x05) {
        auto m = parseMessageRef(content, chunkOffset_);
        if (m)
          assignMessage(out.record, *m);
        else
          bad = m.status();
      } else {
        auto rec = parseRecord(op, content, chunkOffset_);
        if (rec)
          out.record = std::move(rec).value();
        else
          bad = rec.status();
      }
      if (!bad.isOk()) {
        inChunk_ = false;
        canContinue_ = true;
        return dataLoss(str(bad.message(), " (inside the chunk, at ", inner, " in its records)"));
      }
      out.offset = chunkOffset_;
      out.inChunk = true;
      out.offsetInChunk = inner;
      return true;
    }
    inChunk_ = false;
  }
  if (done_) return false;
  return nextTopLevel(out);
}

Result<bool> StreamReader::nextTopLevel(StreamRecord& out) {
  const uint64_t size = src_.size();
  if (!started_) {
    if (size < kMagicSize) {
      done_ = true;
      return dataLoss(str("file is ", size, " bytes, too short for the MCAP magic (offset 0)"));
    }
    char magic[kMagicSize];
    MC_RETURN_IF_ERROR(src_.read(0, kMagicSize, magic));
    if (std::memcmp(magic, kMagic, kMagicSize) != 0) {
      done_ = true;
      return dataLoss("bad magic at offset 0: not an MCAP file");
    }
    runningCrc_ = crc32Update(0, magic, kMagicSize);
    pos_ = lastGoodEnd_ = kMagicSize;
    started_ = true;
  }
  const uint64_t remaining = size - pos_;
  if (remaining == 0) {
    done_ = true;
    return dataLoss(str("file ends at offset ", pos_, " without a Footer record (truncated)"));
  }
  if (remaining < kRecordPrefixSize) {
    done_ = true;
    return dataLoss(
        str("truncated record header at offset ", pos_, ": ", remaining, " bytes left, 9 needed"));
  }
  char prefix[kRecordPrefixSize];
  MC_RETURN_IF_ERROR(src_.read(pos_, kRecordPrefixSize, prefix));
  const uint8_t op = static_cast<uint8_t>(prefix[0]);
  const uint64_t len = getU64(prefix + 1);
  const uint64_t offset = pos_;
  if (len > remaining - kRecordPrefixSize) {
    done_ = true;
    return dataLoss(str(at(op, offset), " claims ", len, " bytes but only ",
                        remaining - kRecordPrefixSize,
                        " remain in the file (truncated or bad length)"));
  }
  if (op == 0x00) {
    done_ = true;
    return dataLoss(str("invalid opcode 0x00 at offset ", offset));
  }
  if (op == 0x02 && len < 20) {
    done_ = true;
    return dataLoss(str(at(op, offset), " has length ", len, ", 20 expected"));
  }
  content_.resizeForOverwrite(static_cast<size_t>(len));
  Status rs = src_.read(pos_ + kRecordPrefixSize, static_cast<size_t>(len), content_.data());
  if (!rs.isOk()) {
    done_ = true;
    return rs;
  }
  pos_ += kRecordPrefixSize + len;
  const uint32_t crcBefore = runningCrc_;
  if (opt_.checkCrcs) {
    runningCrc_ = crc32Update(runningCrc_, prefix, kRecordPrefixSize);
    // The summary CRC stops after the footer's second field.
    const size_t n = op == 0x02 ? 16 : content_.size();
    runningCrc_ = crc32Update(runningCrc_, content_.data(), n);
  }
  out.offset = offset;
  out.inChunk = false;
  out.offsetInChunk = 0;
  // Messages and chunks are parsed in place (no copy of their bulk bytes).
  if (op == 0x05 || op == 0x06) {
    Status bad;
    if (op == 0x05) {
      auto m = parseMessageRef(content_, offset);
      if (!m) {
        bad = m.status();
      } else {
        assignMessage(out.record, *m);
      }
    } else {
      auto c = parseChunkRef(content_, offset);
      if (!c) {
        bad = c.status();
      } else {
        const ChunkRef& chunk = *c;
        std::string_view records;
        // Uncompressed records stay where they were read: chunkBuf_ takes content_'s memory.
        if (chunk.compression.empty()) content_.swap(chunkBuf_);
        Status s =
            expandChunk(chunk, offset, opt_.checkCrcs, opt_.maxChunkBytes, chunkBuf_, records);
        if (!s.isOk()) {
          canContinue_ = true;
          lastGoodEnd_ = pos_;
          return s;
        }
        out.record = Chunk{chunk.messageStartTime,
                           chunk.messageEndTime,
                           chunk.uncompressedSize,
                           chunk.uncompressedCrc,
                           std::string(chunk.compression),
                           opt_.keepChunkBytes ? std::string(chunk.records) : std::string()};
        chunkData_ = records;
        chunkPos_ = 0;
        chunkOffset_ = offset;
        inChunk_ = opt_.expandChunks;
      }
    }
    if (!bad.isOk()) {
      canContinue_ = true;
      crcBroken_ = true;
      return bad;
    }
    lastGoodEnd_ = pos_;
    return true;
  }
  auto parsed = parseRecord(op, content_, offset);
  if (!parsed) {
    canContinue_ = op != 0x02;
    crcBroken_ = true;
    if (op == 0x02) done_ = true;
    return parsed.status();
  }
  Record& rec = parsed.value();
  switch (op) {
    case 0x0F: {
      const uint32_t stored = std::get<DataEnd>(rec).dataSectionCrc;
      if (opt_.checkCrcs && stored != 0 && !crcBroken_ && !afterDataEnd_ && stored != crcBefore) {
        afterDataEnd_ = true;
        runningCrc_ = 0;
        canContinue_ = true;
        return dataLoss(str(at(op, offset), ": data section CRC mismatch (stored ", stored,
                            ", computed ", crcBefore, ")"));
      }
      afterDataEnd_ = true;
      runningCrc_ = 0;
      break;
    }
    case 0x02: {
      done_ = true;
      const Footer& f = std::get<Footer>(rec);
      if (size - pos_ < kMagicSize) {
        return dataLoss(str("file ends at offset ", pos_, " before the closing magic (truncated)"));
      }
      char magic[kMagicSize];
      MC_RETURN_IF_ERROR(src_.read(pos_, kMagicSize, magic));
      if (std::memcmp(magic, kMagic, kMagicSize) != 0) {
        return dataLoss(str("bad closing magic at offset ", pos_));
      }
      if (opt_.checkCrcs && afterDataEnd_ && f.summaryCrc != 0 && runningCrc_ != f.summaryCrc) {
        return dataLoss(str(at(op, offset), ": summary CRC mismatch (stored ", f.summaryCrc,
                            ", computed ", runningCrc_, ")"));
      }
      pos_ += kMagicSize;
      break;
    }
    case 0x09: {
      const Attachment& a = std::get<Attachment>(rec);
      if (opt_.checkCrcs && a.crc != 0) {
        const uint32_t crc = crc32(content_.view().substr(0, attachmentFieldsLength(a)));
        if (crc != a.crc) {
          canContinue_ = true;
          lastGoodEnd_ = pos_;
          return dataLoss(
              str(at(op, offset), ": CRC mismatch (stored ", a.crc, ", computed ", crc, ")"));
        }
      }
      break;
    }
    default:
      break;
  }
  lastGoodEnd_ = pos_;
  out.record = std::move(rec);
  return true;
}

// ---------------------------------------------------------------- McapReader

McapReader::~McapReader() = default;

Result<std::unique_ptr<McapReader>> McapReader::open(const std::string& path) {
  auto src = FileSource::open(path);
  if (!src) return src.status();
  return open(std::unique_ptr<ByteSource>(std::move(src).value()));
}

Result<std::unique_ptr<McapReader>> McapReader::open(std::unique_ptr<ByteSource> source) {
  if (!source) return invalidArgument("null source");
  std::unique_ptr<McapReader> r(new McapReader());
  r->src_ = std::move(source);
  MC_RETURN_IF_ERROR(r->load());
  return r;
}

Result<std::string_view> McapReader::readRecordInto(uint64_t offset, uint64_t length,
                                                    uint8_t expect, ByteBuffer& buf) const {
  const uint64_t size = src_->size();
  if (length < kRecordPrefixSize || offset > size || length > size - offset) {
    return dataLoss(str(at(expect, offset), ": index says ", length,
                        " bytes, beyond the end of the file (", size, " bytes)"));
  }
  buf.resizeForOverwrite(static_cast<size_t>(length));
  MC_RETURN_IF_ERROR(src_->read(offset, buf.size(), buf.data()));
  const uint8_t op = static_cast<uint8_t>(buf.data()[0]);
  const uint64_t len = getU64(buf.data() + 1);
  if (op != expect) {
    return dataLoss(str("index points at offset ", offset, " for a ", opcodeName(expect),
                        " record but finds ", opcodeName(op)));
  }
  if (len != length - kRecordPrefixSize) {
    return dataLoss(str(at(op, offset), ": length ", len, " differs from the index's ",
                        length - kRecordPrefixSize));
  }
  return buf.view().substr(kRecordPrefixSize);
}

Result<Record> McapReader::readRecordAt(uint64_t offset, uint64_t length, uint8_t expect) const {
  ByteBuffer buf;
  auto content = readRecordInto(offset, length, expect, buf);
  if (!content) return content.status();
  return parseRecord(expect, *content, offset);
}

Status McapReader::load() {
  const uint64_t size = src_->size();
  char magic[kMagicSize];
  if (size < kMagicSize) {
    return dataLoss(str("file is ", size, " bytes, too short for the MCAP magic (offset 0)"));
  }
  MC_RETURN_IF_ERROR(src_->read(0, kMagicSize, magic));
  if (std::memcmp(magic, kMagic, kMagicSize) != 0) {
    return dataLoss("bad magic at offset 0: not an MCAP file");
  }
  if (size < kMagicSize * 2 + kFooterRecordSize + kRecordPrefixSize) {
    scanReason_ = "the file is too short for a footer: cut short";
    return scan();
  }
  const uint64_t footerOffset = size - kMagicSize - kFooterRecordSize;
  char tail[kFooterRecordSize + kMagicSize];
  MC_RETURN_IF_ERROR(src_->read(footerOffset, sizeof tail, tail));
  if (std::memcmp(tail + kFooterRecordSize, kMagic, kMagicSize) != 0 || tail[0] != 0x02 ||
      getU64(tail + 1) != 20) {
    scanReason_ = "no footer at the end: the recording did not finish (or was cut short)";
    return scan();  // the scan reports where it ends
  }
  Footer footer{getU64(tail + 9), getU64(tail + 17), getU32(tail + 25)};
  // Header.
  char prefix[kRecordPrefixSize];
  MC_RETURN_IF_ERROR(src_->read(kMagicSize, kRecordPrefixSize, prefix));
  const uint64_t hlen = getU64(prefix + 1);
  if (prefix[0] != 0x01)
    return dataLoss(str("offset 8: expected a Header record, found ",
                        opcodeName(static_cast<uint8_t>(prefix[0]))));
  if (hlen > footerOffset - kMagicSize - kRecordPrefixSize) {
    return dataLoss(str("Header record at offset 8 claims ", hlen, " bytes, beyond the data"));
  }
  auto header = readRecordAt(kMagicSize, hlen + kRecordPrefixSize, 0x01);
  if (!header) return header.status();
  header_ = std::get<Header>(header.value());
  if (footer.summaryStart == 0) {
    scanReason_ = "the file is complete but was written without a summary";
    return scan();
  }
  MC_RETURN_IF_ERROR(loadSummary(footer, footerOffset));
  if (chunks_.empty() && !(stats_.messageCount == 0 && stats_.chunkCount == 0 && hasStats_)) {
    // Messages may live outside chunks, which only a scan finds.
    scanReason_ = "the summary indexes no chunks (messages outside chunks)";
    return scan();
  }
  // The summary's Schema, Channel and Statistics records are optional: without every channel
  // the chunks refer to (and every schema those name), or without the counts, the summary
  // cannot serve the reads, and the data section is read instead.
  bool channelsKnown = true;
  auto known = [&](uint16_t id) {
    auto c = channels_.find(id);
    return c != channels_.end() && (c->second.schemaId == 0 || schemas_.count(c->second.schemaId));
  };
  for (const auto& c : chunks_)
    for (const auto& [id, offset] : c.messageIndexOffsets)
      channelsKnown = channelsKnown && known(id);
  for (const auto& [id, n] : stats_.channelMessageCounts)
    channelsKnown = channelsKnown && known(id);
  if (stats_.messageCount > 0 && channels_.empty()) channelsKnown = false;
  if (!channelsKnown || !hasStats_) {
    scanReason_ = !channelsKnown ? "the summary does not repeat every channel and schema"
                                 : "the summary has no Statistics record";
    Status s = scan();
    if (s.isOk() || !channelsKnown) return s;
    // The data section is damaged somewhere, but the summary can serve the reads (only its
    // counts are missing): read through it, as without the scan, the damage found where it is.
    clearIndex();
    hasStats_ = false;
    scanReason_.clear();
    MC_RETURN_IF_ERROR(loadSummary(footer, footerOffset));
  }
  indexed_ = true;
  return Status::ok();
}

Status McapReader::loadSummary(const Footer& footer, uint64_t footerOffset) {
  if (footer.summaryStart < kMagicSize || footer.summaryStart > footerOffset) {
    return dataLoss(str("Footer record at offset ", footerOffset, ": summary start ",
                        footer.summaryStart, " is outside the file"));
  }
  ByteBuffer bytes;
  bytes.resizeForOverwrite(static_cast<size_t>(footerOffset - footer.summaryStart));
  MC_RETURN_IF_ERROR(src_->read(footer.summaryStart, bytes.size(), bytes.data()));
  const std::string_view buf = bytes.view();
  if (footer.summaryCrc != 0) {
    char fprefix[kRecordPrefixSize + 16];
    MC_RETURN_IF_ERROR(src_->read(footerOffset, sizeof fprefix, fprefix));
    uint32_t crc = crc32(buf);
    crc = crc32Update(crc, fprefix, sizeof fprefix);
    if (crc != footer.summaryCrc) {
      return dataLoss(str("Footer record at offset ", footerOffset,
                          ": summary CRC mismatch (stored ", footer.summaryCrc, ", computed ", crc,
                          ")"));
    }
  }
  size_t p = 0;
  while (p < buf.size()) {
    const uint64_t off = footer.summaryStart + p;
    if (buf.size() - p < kRecordPrefixSize) {
      return dataLoss(str("truncated record header at offset ", off, " in the summary"));
    }
    const uint8_t op = static_cast<uint8_t>(buf[p]);
    const uint64_t len = getU64(buf.data() + p + 1);
    if (len > buf.size() - p - kRecordPrefixSize) {
      return dataLoss(str(at(op, off), " claims ", len, " bytes, beyond the summary section"));
    }
    auto rec = parseRecord(op, buf.substr(p + kRecordPrefixSize, len), off);
    if (!rec) return rec.status();
    p += kRecordPrefixSize + static_cast<size_t>(len);
    std::visit(
        [&](auto& r) {
          using T = std::decay_t<decltype(r)>;
          if constexpr (std::is_same_v<T, Schema>) {
            if (r.id != 0) schemas_[r.id] = std::move(r);
          } else if constexpr (std::is_same_v<T, Channel>) {
            channels_[r.id] = std::move(r);
          } else if constexpr (std::is_same_v<T, ChunkIndex>) {
            chunks_.push_back(std::move(r));
          } else if constexpr (std::is_same_v<T, AttachmentIndex>) {
            attachments_.push_back(std::move(r));
          } else if constexpr (std::is_same_v<T, MetadataIndex>) {
            metadata_.push_back(std::move(r));
          } else if constexpr (std::is_same_v<T, Statistics>) {
            stats_ = std::move(r);
            hasStats_ = true;
          }
        },
        rec.value());
  }
  for (const auto& c : chunks_) {
    if (c.chunkLength < kRecordPrefixSize || c.chunkStartOffset < kMagicSize ||
        c.chunkStartOffset > footer.summaryStart ||
        c.chunkLength > footer.summaryStart - c.chunkStartOffset) {
      return dataLoss(str("ChunkIndex in the summary: chunk at ", c.chunkStartOffset, " length ",
                          c.chunkLength, " lies outside the data section"));
    }
  }
  if (!hasStats_) {
    stats_.chunkCount = static_cast<uint32_t>(chunks_.size());
    stats_.schemaCount = static_cast<uint16_t>(schemas_.size());
    stats_.channelCount = static_cast<uint32_t>(channels_.size());
    stats_.attachmentCount = static_cast<uint32_t>(attachments_.size());
    stats_.metadataCount = static_cast<uint32_t>(metadata_.size());
  }
  return Status::ok();
}

void McapReader::clearIndex() {
  schemas_.clear();
  channels_.clear();
  chunks_.clear();
  attachments_.clear();
  metadata_.clear();
  loose_.clear();
  stats_ = Statistics{};
}

Status McapReader::scan() {
  clearIndex();
  hasStats_ = true;
  StreamReader reader(*src_);
  StreamRecord sr;
  bool first = true;
  bool dataEnded = false;
  ChunkIndex* openChunk = nullptr;
  auto noteTime = [&](uint64_t t) {
    if (stats_.messageCount == 0) {
      stats_.messageStartTime = stats_.messageEndTime = t;
    } else {
      stats_.messageStartTime = std::min(stats_.messageStartTime, t);
      stats_.messageEndTime = std::max(stats_.messageEndTime, t);
    }
  };
  for (;;) {
    const uint64_t before = reader.position();
    auto r = reader.next(sr);
    if (!r) return r.status();
    if (!*r) break;
    if (!sr.inChunk) openChunk = nullptr;
    std::visit(
        [&](auto& rec) {
          using T = std::decay_t<decltype(rec)>;
          if constexpr (std::is_same_v<T, Header>) {
            if (first) header_ = rec;
          } else if constexpr (std::is_same_v<T, Schema>) {
            if (rec.id != 0 && !dataEnded) schemas_[rec.id] = rec;
          } else if constexpr (std::is_same_v<T, Channel>) {
            if (!dataEnded) channels_[rec.id] = rec;
          } else if constexpr (std::is_same_v<T, Chunk>) {
            ChunkIndex ci;
            ci.messageStartTime = rec.messageStartTime;
            ci.messageEndTime = rec.messageEndTime;
            ci.chunkStartOffset = sr.offset;
            ci.chunkLength = reader.position() - before;
            ci.compression = rec.compression;
            ci.uncompressedSize = rec.uncompressedSize;
            ci.compressedSize = ci.chunkLength;  // approximate: payload + chunk header
            chunks_.push_back(std::move(ci));
            openChunk = &chunks_.back();
            openChunk->messageStartTime = UINT64_MAX;
            openChunk->messageEndTime = 0;
            ++stats_.chunkCount;
          } else if constexpr (std::is_same_v<T, Message>) {
            if (dataEnded) return;
            noteTime(rec.logTime);
            ++stats_.messageCount;
            ++stats_.channelMessageCounts[rec.channelId];
            if (sr.inChunk && openChunk) {
              // Times from the messages themselves: chunk headers may be wrong or zero.
              openChunk->messageStartTime = std::min(openChunk->messageStartTime, rec.logTime);
              openChunk->messageEndTime = std::max(openChunk->messageEndTime, rec.logTime);
            } else if (!sr.inChunk) {
              loose_.push_back({rec.logTime, sr.offset, reader.position() - before, rec.channelId});
            }
          } else if constexpr (std::is_same_v<T, Attachment>) {
            if (dataEnded) return;
            attachments_.push_back({sr.offset, reader.position() - before, rec.logTime,
                                    rec.createTime, rec.data.size(), rec.name, rec.mediaType});
            ++stats_.attachmentCount;
          } else if constexpr (std::is_same_v<T, Metadata>) {
            if (dataEnded) return;
            metadata_.push_back({sr.offset, reader.position() - before, rec.name});
            ++stats_.metadataCount;
          } else if constexpr (std::is_same_v<T, DataEnd>) {
            dataEnded = true;
          }
        },
        sr.record);
    first = false;
  }
  for (auto& c : chunks_) {
    if (c.messageStartTime == UINT64_MAX) c.messageStartTime = c.messageEndTime = 0;
  }
  stats_.schemaCount = static_cast<uint16_t>(schemas_.size());
  stats_.channelCount = static_cast<uint32_t>(channels_.size());
  indexed_ = false;
  return Status::ok();
}

Result<Attachment> McapReader::readAttachment(const AttachmentIndex& index) const {
  auto rec = readRecordAt(index.offset, index.length, 0x09);
  if (!rec) return rec.status();
  return std::get<Attachment>(std::move(rec).value());
}

Result<Metadata> McapReader::readMetadata(const MetadataIndex& index) const {
  auto rec = readRecordAt(index.offset, index.length, 0x0C);
  if (!rec) return rec.status();
  return std::get<Metadata>(std::move(rec).value());
}

BagInfo McapReader::info() const {
  BagInfo info;
  info.fileBytes = src_->size();
  info.profile = header_.profile;
  info.library = header_.library;
  info.messageCount = stats_.messageCount;
  info.startNs = stats_.messageStartTime;
  info.endNs = stats_.messageEndTime;
  info.chunkCount = chunks_.size();
  info.attachmentCount = attachments_.size();
  info.metadataCount = metadata_.size();
  info.indexed = indexed_;
  for (const auto& c : chunks_) {
    ++info.chunksByCompression[c.compression.empty() ? "none" : c.compression];
    info.compressedBytes += c.compressedSize;
    info.uncompressedBytes += c.uncompressedSize;
  }
  std::map<uint16_t, uint64_t> counts = stats_.channelMessageCounts;
  if (counts.empty() && stats_.messageCount > 0) {
    // Statistics without per-channel counts: count them.
    (void)forEach({}, [&](const MessageView& m) {
      ++counts[m.message.channelId];
      return true;
    });
  }
  for (const auto& [id, ch] : channels_) {
    TopicInfo t;
    t.topic = ch.topic;
    t.channelId = id;
    t.messageEncoding = ch.messageEncoding;
    auto s = schemas_.find(ch.schemaId);
    if (s != schemas_.end()) {
      t.schemaName = s->second.name;
      t.schemaEncoding = s->second.encoding;
    }
    auto c = counts.find(id);
    t.messageCount = c == counts.end() ? 0 : c->second;
    info.topics.push_back(std::move(t));
  }
  std::sort(info.topics.begin(), info.topics.end(),
            [](const TopicInfo& a, const TopicInfo& b) { return a.topic < b.topic; });
  return info;
}

// ---------------------------------------------------------------- MessageCursor

struct MessageCursor::Impl {
  const McapReader* reader = nullptr;
  ReadFilter filter;
  bool allChannels = true;
  std::set<uint16_t> wanted;
  struct Source {
    uint64_t start;
    uint64_t offset;
    size_t index;
    bool loose;
  };
  std::vector<Source> sources;
  size_t nextSource = 0;
  // The bytes of one loaded chunk (its uncompressed records) or loose message, kept while
  // messages parsed from it wait in the heap or the last one handed out is being used.
  // Slots are recycled with their capacity, so steady-state reading allocates nothing.
  struct Slot {
    ByteBuffer bytes;
    size_t pending = 0;
  };
  std::vector<Slot> slots;
  std::vector<uint32_t> freeSlots;
  static constexpr uint32_t kNoSlot = UINT32_MAX;
  uint32_t held = kNoSlot;  // slot of the message handed out last
  ByteBuffer scratch;       // compressed chunk records, before decompression
  struct Pending {
    uint64_t logTime;
    uint64_t fileOffset;
    uint64_t inner;
    MessageRef message;  // data views slots[slot].bytes
    uint32_t slot;
  };
  struct Later {
    bool operator()(const Pending& a, const Pending& b) const {
      if (a.logTime != b.logTime) return a.logTime > b.logTime;
      if (a.fileOffset != b.fileOffset) return a.fileOffset > b.fileOffset;
      return a.inner > b.inner;
    }
  };
  std::priority_queue<Pending, std::vector<Pending>, Later> heap;

  bool keep(const MessageRef& m) const {
    if (m.logTime < filter.startNs || m.logTime >= filter.endNs) return false;
    return allChannels || wanted.count(m.channelId) > 0;
  }

  uint32_t takeSlot() {
    if (!freeSlots.empty()) {
      uint32_t s = freeSlots.back();
      freeSlots.pop_back();
      return s;
    }
    slots.emplace_back();
    return static_cast<uint32_t>(slots.size() - 1);
  }
  void releaseIfUnused(uint32_t s) {
    if (slots[s].pending == 0) freeSlots.push_back(s);
  }

  void push(const MessageRef& m, uint64_t fileOffset, uint64_t inner, uint32_t slot) {
    heap.push({m.logTime, fileOffset, inner, m, slot});
    ++slots[slot].pending;
  }

  Status load(const Source& s) {
    const uint32_t slot = takeSlot();
    Status st = loadInto(s, slot);
    releaseIfUnused(slot);
    return st;
  }

  Status loadInto(const Source& s, uint32_t slot) {
    ByteBuffer& bytes = slots[slot].bytes;
    if (s.loose) {
      const auto& l = reader->loose_[s.index];
      auto content = reader->readRecordInto(l.offset, l.length, 0x05, bytes);
      if (!content) return content.status();
      auto m = parseMessageRef(*content, l.offset);
      if (!m) return m.status();
      if (keep(*m)) push(*m, l.offset, 0, slot);
      return Status::ok();
    }
    const ChunkIndex& ci = reader->chunks_[s.index];
    // Uncompressed records are used where they were read, so a chunk the index calls
    // uncompressed is read into the slot itself, a compressed one into scratch, from where
    // it is decompressed into the slot. When the chunk's header contradicts the index, the
    // buffers swap (views into them stay valid).
    const bool readIntoSlot = ci.compression.empty();
    auto content = reader->readRecordInto(ci.chunkStartOffset, ci.chunkLength, 0x06,
                                          readIntoSlot ? bytes : scratch);
    if (!content) return content.status();
    auto chunk = parseChunkRef(*content, ci.chunkStartOffset);
    if (!chunk) return chunk.status();
    if (chunk->compression.empty() != readIntoSlot) bytes.swap(scratch);
    std::string_view records;
    MC_RETURN_IF_ERROR(expandChunk(*chunk, ci.chunkStartOffset, true, 4ull << 30, bytes, records));
    size_t p = 0;
    while (p < records.size()) {  // framing already checked
      const uint8_t op = static_cast<uint8_t>(records[p]);
      const uint64_t len = getU64(records.data() + p + 1);
      if (op == 0x05) {
        auto m = parseMessageRef(records.substr(p + kRecordPrefixSize, len), ci.chunkStartOffset);
        if (!m) return dataLoss(str(m.status().message(), " (inside the chunk at ", p, ")"));
        if (keep(*m)) push(*m, ci.chunkStartOffset, p, slot);
      }
      p += kRecordPrefixSize + static_cast<size_t>(len);
    }
    return Status::ok();
  }

  // The next message in order, or false at the end. Its data stays valid until the next call.
  Result<bool> advance(MessageRef& out) {
    if (held != kNoSlot) {
      releaseIfUnused(held);
      held = kNoSlot;
    }
    while (nextSource < sources.size() &&
           (heap.empty() || sources[nextSource].start <= heap.top().logTime)) {
      MC_RETURN_IF_ERROR(load(sources[nextSource]));
      ++nextSource;
    }
    if (heap.empty()) return false;
    const Pending& top = heap.top();
    out = top.message;
    held = top.slot;
    --slots[held].pending;
    heap.pop();
    return true;
  }

  void describe(uint16_t channelId, const Channel*& channel, const Schema*& schema) const {
    auto ch = reader->channels_.find(channelId);
    channel = ch == reader->channels_.end() ? nullptr : &ch->second;
    schema = nullptr;
    if (channel) {
      auto sc = reader->schemas_.find(channel->schemaId);
      if (sc != reader->schemas_.end()) schema = &sc->second;
    }
  }
};

namespace {
// A message whose channel the file never defines: a reader hands out no message without one.
Status undefinedChannel(uint16_t id, uint64_t logTime) {
  return dataLoss(str("a message (log time ", logTime, ") on channel ", id,
                      ", which the file never defines (no Channel record): the file is damaged; "
                      "'modelcap bag recover' keeps what can be read"));
}
}  // namespace

MessageCursor::MessageCursor(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MessageCursor::~MessageCursor() = default;

Result<std::unique_ptr<MessageCursor>> McapReader::messages(const ReadFilter& filter) const {
  auto impl = std::make_unique<MessageCursor::Impl>();
  impl->reader = this;
  impl->filter = filter;
  impl->allChannels = filter.topics.empty();
  for (const auto& [id, ch] : channels_) {
    if (filter.topics.count(ch.topic)) impl->wanted.insert(id);
  }
  if (filter.startNs < filter.endNs && (impl->allChannels || !impl->wanted.empty())) {
    for (size_t i = 0; i < chunks_.size(); ++i) {
      const ChunkIndex& c = chunks_[i];
      if (c.messageEndTime < filter.startNs || c.messageStartTime >= filter.endNs) continue;
      if (!impl->allChannels && !c.messageIndexOffsets.empty()) {
        bool any = false;
        for (uint16_t id : impl->wanted) any = any || c.messageIndexOffsets.count(id) > 0;
        if (!any) continue;
      }
      impl->sources.push_back({c.messageStartTime, c.chunkStartOffset, i, false});
    }
    for (size_t i = 0; i < loose_.size(); ++i) {
      const auto& l = loose_[i];
      if (l.logTime < filter.startNs || l.logTime >= filter.endNs) continue;
      if (!impl->allChannels && !impl->wanted.count(l.channelId)) continue;
      impl->sources.push_back({l.logTime, l.offset, i, true});
    }
  }
  std::sort(impl->sources.begin(), impl->sources.end(), [](const auto& a, const auto& b) {
    return a.start != b.start ? a.start < b.start : a.offset < b.offset;
  });
  return std::unique_ptr<MessageCursor>(new MessageCursor(std::move(impl)));
}

Result<bool> MessageCursor::next(BorrowedMessage& out) {
  auto r = impl_->advance(out.message);
  if (!r || !*r) return r;
  impl_->describe(out.message.channelId, out.channel, out.schema);
  if (!out.channel) return undefinedChannel(out.message.channelId, out.message.logTime);
  return true;
}

Result<bool> MessageCursor::next(MessageView& out) {
  MessageRef m;
  auto r = impl_->advance(m);
  if (!r || !*r) return r;
  out.message.channelId = m.channelId;
  out.message.sequence = m.sequence;
  out.message.logTime = m.logTime;
  out.message.publishTime = m.publishTime;
  out.message.data.assign(m.data);  // reuses the string's capacity
  impl_->describe(m.channelId, out.channel, out.schema);
  if (!out.channel) return undefinedChannel(m.channelId, m.logTime);
  return true;
}

}  // namespace modelcap::bag
