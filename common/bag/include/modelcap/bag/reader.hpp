// Reading MCAP files: StreamReader (front to back, no summary needed, survives files cut
// short) and McapReader (indexed by the summary; falls back to one scan without it).
// Every failure is a Status (kDataLoss for damaged data) naming the byte offset and the record
// kind. Lengths are checked against the file size before anything is allocated, and
// decompression output is bounded by the declared size.
// Record and chunk bytes live in ByteBuffers that each reader or cursor reuses (capacity is
// kept), and messages are parsed in place, so reading does not allocate per record.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "modelcap/bag/buffer.hpp"
#include "modelcap/bag/io.hpp"
#include "modelcap/bag/records.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap::bag {

struct StreamOptions {
  bool checkCrcs = true;        // chunk, data-section, summary and attachment CRCs (when non-zero)
  bool expandChunks = true;     // yield the records inside each chunk after the Chunk itself
  bool keepChunkBytes = false;  // keep Chunk::records (compressed) in yielded Chunk records
  uint64_t maxChunkBytes = 4ull << 30;  // refuse chunks that claim more (uncompressed)
};

// One record as the stream reader yields it.
struct StreamRecord {
  Record record;
  uint64_t offset = 0;         // file offset of the record, or of its chunk when inChunk
  bool inChunk = false;        // came out of a chunk
  uint64_t offsetInChunk = 0;  // offset in the uncompressed chunk records when inChunk
};

class StreamReader {
 public:
  // The source must outlive the reader.
  explicit StreamReader(const ByteSource& source, StreamOptions options = {});

  // Yields the next record into `out`: true = got one, false = clean end (footer + magic
  // read). An error stops the stream; canContinue() then says whether the damage was inside
  // a well-framed record (a bad chunk CRC, say) so that next() can go on after it.
  Result<bool> next(StreamRecord& out);
  bool canContinue() const { return canContinue_; }
  // File offset of the next top-level record (where a truncated file stopped being readable).
  uint64_t position() const { return pos_; }
  // Offset just past the last complete top-level record (safe truncation point).
  uint64_t lastGoodEnd() const { return lastGoodEnd_; }

 private:
  Result<bool> nextTopLevel(StreamRecord& out);

  const ByteSource& src_;
  StreamOptions opt_;
  uint64_t pos_ = 0;
  uint64_t lastGoodEnd_ = 0;
  bool started_ = false;
  bool done_ = false;
  bool canContinue_ = false;
  bool afterDataEnd_ = false;
  uint32_t runningCrc_ = 0;  // data section until Data End, then the summary
  bool crcBroken_ = false;   // some bytes were skipped: the data CRC cannot be checked
  ByteBuffer content_;       // the current top-level record's content
  // Open chunk being expanded: its uncompressed records (in chunkBuf_).
  ByteBuffer chunkBuf_;
  std::string_view chunkData_;
  size_t chunkPos_ = 0;
  uint64_t chunkOffset_ = 0;
  bool inChunk_ = false;
};

// A message as McapReader yields it, with its channel and schema (schema may be null).
// The cursor copies the payload into message.data, reusing that string's capacity: keep one
// MessageView across next() calls (as forEach does) and reading does not allocate.
struct MessageView {
  Message message;
  const Channel* channel = nullptr;
  const Schema* schema = nullptr;
};

// The same without a copy: message.data points into the cursor's chunk buffer and is valid
// until the next call to next() on that cursor, or its destruction (copy it to keep it).
struct BorrowedMessage {
  MessageRef message;
  const Channel* channel = nullptr;
  const Schema* schema = nullptr;
};

// Which messages to read. Time range is [startNs, endNs) on log time.
struct ReadFilter {
  std::set<std::string> topics;  // empty = all topics
  uint64_t startNs = 0;
  uint64_t endNs = UINT64_MAX;
};

// What a file holds, for `bag info`.
struct TopicInfo {
  std::string topic;
  uint16_t channelId = 0;
  std::string schemaName;  // the message type, e.g. "modelcap.msgs.Image"
  std::string schemaEncoding;
  std::string messageEncoding;
  uint64_t messageCount = 0;
};
struct BagInfo {
  uint64_t fileBytes = 0;
  std::string profile;
  std::string library;
  uint64_t messageCount = 0;
  uint64_t startNs = 0;  // earliest log time (0 if no messages)
  uint64_t endNs = 0;    // latest log time
  uint64_t durationNs() const { return endNs - startNs; }
  uint64_t chunkCount = 0;
  uint64_t attachmentCount = 0;
  uint64_t metadataCount = 0;
  std::map<std::string, uint64_t> chunksByCompression;  // "none"/"zstd"/"lz4" -> chunks
  uint64_t compressedBytes = 0;                         // sum of chunk payloads as stored
  uint64_t uncompressedBytes = 0;                       // and uncompressed
  bool indexed = false;           // read from the summary (else from a full scan)
  std::vector<TopicInfo> topics;  // sorted by topic
};

class MessageCursor;

class McapReader {
 public:
  static Result<std::unique_ptr<McapReader>> open(const std::string& path);
  // Takes a source (e.g. a MemorySource over bytes that outlive the reader).
  static Result<std::unique_ptr<McapReader>> open(std::unique_ptr<ByteSource> source);
  ~McapReader();

  const Header& header() const { return header_; }
  // True when a summary with chunk indexes was found; false when the file was scanned.
  bool indexed() const { return indexed_; }
  // Why the file was scanned instead (empty when indexed).
  const std::string& scanReason() const { return scanReason_; }
  const std::map<uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<uint16_t, Channel>& channels() const { return channels_; }
  // From the summary, or computed by the scan.
  const Statistics& statistics() const { return stats_; }
  const std::vector<ChunkIndex>& chunkIndexes() const { return chunks_; }
  const std::vector<AttachmentIndex>& attachmentIndexes() const { return attachments_; }
  const std::vector<MetadataIndex>& metadataIndexes() const { return metadata_; }

  // Messages in log-time order (equal times in file order) passing the filter.
  Result<std::unique_ptr<MessageCursor>> messages(const ReadFilter& filter = {}) const;
  // Convenience: calls `fn` for each message until it returns false.
  template <typename Fn>
  Status forEach(const ReadFilter& filter, Fn&& fn) const;
  // The same with BorrowedMessage (payload not copied; valid during the call only).
  template <typename Fn>
  Status forEachBorrowed(const ReadFilter& filter, Fn&& fn) const;

  Result<Attachment> readAttachment(const AttachmentIndex& index) const;
  Result<Metadata> readMetadata(const MetadataIndex& index) const;

  BagInfo info() const;
  const ByteSource& source() const { return *src_; }

 private:
  friend class MessageCursor;
  McapReader() = default;
  Status load();
  Status loadSummary(const Footer& footer, uint64_t footerOffset);
  Status scan();
  // Forgets what the summary or a scan found (schemas, channels, indexes, statistics).
  void clearIndex();
  // Reads the record [offset, offset + length) into `buf`, checks its opcode and length
  // and returns its content (a view into `buf`).
  Result<std::string_view> readRecordInto(uint64_t offset, uint64_t length, uint8_t expectOpcode,
                                          ByteBuffer& buf) const;
  Result<Record> readRecordAt(uint64_t offset, uint64_t length, uint8_t expectOpcode) const;

  std::unique_ptr<ByteSource> src_;
  Header header_;
  bool indexed_ = false;
  std::string scanReason_;
  bool hasStats_ = false;
  std::map<uint16_t, Schema> schemas_;
  std::map<uint16_t, Channel> channels_;
  Statistics stats_;
  std::vector<ChunkIndex> chunks_;
  std::vector<AttachmentIndex> attachments_;
  std::vector<MetadataIndex> metadata_;
  // Messages outside chunks (scan only): (logTime, file offset, record length).
  struct Loose {
    uint64_t logTime;
    uint64_t offset;
    uint64_t length;
    uint16_t channelId;
  };
  std::vector<Loose> loose_;
};

// Pull-style iteration: `while (true) { auto r = cursor->next(view); if (!r) error; if
// (!*r) break; ... }`. Loads one chunk at a time as time advances, into buffers it reuses.
class MessageCursor {
 public:
  Result<bool> next(MessageView& out);      // payload copied into out.message.data
  Result<bool> next(BorrowedMessage& out);  // payload viewed in place, valid until next call
  ~MessageCursor();

 private:
  friend class McapReader;
  struct Impl;
  explicit MessageCursor(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

template <typename Fn>
Status McapReader::forEach(const ReadFilter& filter, Fn&& fn) const {
  auto cursor = messages(filter);
  if (!cursor) return cursor.status();
  MessageView view;
  for (;;) {
    auto r = cursor.value()->next(view);
    if (!r) return r.status();
    if (!*r) return Status::ok();
    if (!fn(view)) return Status::ok();
  }
}

template <typename Fn>
Status McapReader::forEachBorrowed(const ReadFilter& filter, Fn&& fn) const {
  auto cursor = messages(filter);
  if (!cursor) return cursor.status();
  BorrowedMessage view;
  for (;;) {
    auto r = cursor.value()->next(view);
    if (!r) return r.status();
    if (!*r) return Status::ok();
    if (!fn(view)) return Status::ok();
  }
}

}  // namespace modelcap::bag
