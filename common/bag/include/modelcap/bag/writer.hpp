// McapWriter: writes chunked, compressed, indexed, CRC-checked MCAP files.
//
// Layout written: magic, Header, then for each schema/channel its record as soon as it is
// added, then Chunks (each followed by one Message Index per channel in it), Attachments and
// Metadata in call order, Data End (with the data-section CRC), the summary (Schemas,
// Channels, Statistics, Chunk Indexes, Attachment Indexes, Metadata Indexes, grouped by
// opcode), Summary Offsets, Footer (with the summary CRC) and magic.
// Crash safety: a chunk goes to the sink whole, so a writer killed at any point leaves every
// earlier chunk complete and readable by StreamReader and recoverable by recover().
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "modelcap/bag/buffer.hpp"
#include "modelcap/bag/io.hpp"
#include "modelcap/bag/records.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap::bag {

enum class Compression { kNone, kLz4, kZstd };
// "" / "lz4" / "zstd" as MCAP names them.
const char* compressionName(Compression c);
// Parses "none" (or ""), "lz4", "zstd".
Result<Compression> parseCompression(std::string_view name);

struct WriterOptions {
  std::string profile;  // MCAP Header profile; "" for the Protobuf profile
  std::string library = "modelcap-bag 0.1";
  Compression compression = Compression::kZstd;
  int compressionLevel = 1;  // zstd level (1 = fast) or lz4 level (0 = fast)
  // A chunk is closed once its uncompressed records reach this many bytes (default 4 MiB,
  // ~ 1/6 s of one 1080p camera). A message larger than this gets a chunk of its own.
  uint64_t chunkSize = 4ull << 20;
  bool crcs = true;  // chunk CRCs, data-section CRC and summary CRC (0 = none when false)
  // > 0: after a chunk is written, the file is synced to storage (fdatasync) when this many
  // seconds have passed since the last sync, and at close: a power cut loses at most about
  // this much. 0: never (the page cache decides when the bytes reach the disk).
  double fsyncIntervalSec = 0;
  // Split: when > 0, a new file is started at the first chunk boundary after a file holds
  // this many bytes. Each file is a complete MCAP file with every schema and channel.
  uint64_t splitBytes = 0;
  // Where split files go: called with the file index 0, 1, ... When empty, a writer opened
  // with a path "dir/foo.mcap" writes dir/foo_0.mcap, dir/foo_1.mcap, ...
  std::function<Result<std::unique_ptr<ByteSink>>(int index)> openSplit;

  Status validate() const;
};

// Counts of one finished file (also what recover() reports).
struct WriteSummary {
  uint64_t messages = 0;
  uint64_t chunks = 0;
  uint64_t schemas = 0;
  uint64_t channels = 0;
  uint64_t attachments = 0;
  uint64_t metadata = 0;
  uint64_t bytes = 0;  // file size
};

class McapWriter {
 public:
  // Writes to `path` (or to path-derived split files when options.splitBytes > 0).
  static Result<std::unique_ptr<McapWriter>> open(const std::string& path, WriterOptions options);
  // Writes to any sink (no splitting unless options.openSplit is set; then `sink` is unused
  // and may be null).
  static Result<std::unique_ptr<McapWriter>> open(std::unique_ptr<ByteSink> sink,
                                                  WriterOptions options);
  ~McapWriter();  // closes if close() was not called (errors are lost: call close())

  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  // Registers a schema; returns its id (1, 2, ...). Adding the same (name, encoding, data)
  // again returns the existing id. Protobuf profile: encoding "protobuf", name = full type
  // name, data = serialized google.protobuf.FileDescriptorSet.
  Result<uint16_t> addSchema(std::string_view name, std::string_view encoding,
                             std::string_view data);
  // Registers a channel (one per topic); schemaId 0 = schemaless. Returns its id (1, 2, ...).
  Result<uint16_t> addChannel(std::string_view topic, uint16_t schemaId,
                              std::string_view messageEncoding, const StringMap& metadata = {});
  // Protobuf profile shortcut: schema (typeName, "protobuf", descriptorSet) + channel
  // (topic, "protobuf"). Returns the channel id.
  Result<uint16_t> addProtobufTopic(std::string_view topic, std::string_view typeName,
                                    std::string_view descriptorSet);

  // Appends one message. Times in ns. Messages may come in any time order; readers sort.
  Status write(uint16_t channelId, uint32_t sequence, uint64_t logTimeNs, uint64_t publishTimeNs,
               std::string_view bytes);
  // Attachments and metadata go between chunks (the open chunk is closed first).
  Status addAttachment(const Attachment& attachment);
  Status addMetadata(const Metadata& metadata);

  // Closes the open chunk and flushes the sink: everything written so far survives a crash.
  Status flush();
  // Finishes the file (Data End, summary, footer). Further calls return kFailedPrecondition.
  Status close();

  // Files written so far (paths when opened with a path, "sink#i" otherwise), and counts
  // of the current file.
  const std::vector<std::string>& files() const { return files_; }
  const WriteSummary& summary() const { return current_; }

 private:
  McapWriter() = default;
  Status startFile();
  Status finishFile();
  Status emit(std::string_view bytes);
  Status emitWithCrc(std::string_view bytes, uint32_t crc);
  Status emitRaw(std::string_view bytes);
  Status closeChunk();
  Status writeBigMessage(uint16_t channelId, uint32_t sequence, uint64_t logTime,
                         uint64_t publishTime, std::string_view bytes);
  void noteMessage(uint16_t channelId, uint64_t logTime);

  WriterOptions options_;
  std::string basePath_;
  std::unique_ptr<ByteSink> sink_;
  std::chrono::steady_clock::time_point lastSync_ = std::chrono::steady_clock::now();
  int fileIndex_ = 0;
  bool closed_ = false;
  Status failed_;  // sticky: after a sink error every call returns it

  // Whole-recording registries (re-emitted at the start of every split file).
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;

  // Per-file state.
  uint64_t position_ = 0;
  uint32_t dataCrc_ = 0;
  Statistics stats_;
  std::vector<ChunkIndex> chunkIndexes_;
  std::vector<AttachmentIndex> attachmentIndexes_;
  std::vector<MetadataIndex> metadataIndexes_;
  WriteSummary current_;
  std::vector<std::string> files_;

  // Open chunk.
  std::string chunkRecords_;
  ByteBuffer compressed_;
  std::string scratch_;
  uint64_t chunkStart_ = 0;
  uint64_t chunkEnd_ = 0;
  bool chunkHasMessages_ = false;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunkIndex_;
};

}  // namespace modelcap::bag
