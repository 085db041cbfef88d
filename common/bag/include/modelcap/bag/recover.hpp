// recover(): rewrites an MCAP file whose writer died (no summary, cut mid-chunk, or with
// damaged chunks) into a complete, indexed file.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "modelcap/bag/io.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap::bag {

struct RecoverOptions {
  WriterOptions writer;  // compression, chunk size, ... of the rewritten file
};

struct RecoverResult {
  WriteSummary written;            // what the new file holds
  uint64_t chunksKept = 0;         // complete chunks found in the input
  uint64_t chunksDropped = 0;      // well-framed chunks with a bad CRC or bad compressed data
  uint64_t looseMessages = 0;      // messages found outside chunks
  uint64_t messagesDropped = 0;    // messages on channels never defined
  uint64_t inputBytes = 0;         // size of the input
  uint64_t goodBytes = 0;          // input prefix that was readable
  uint64_t untrustedDropped = 0;   // records outside chunks of a data section that failed its
                                   // CRC, with no intact copy in the summary
  uint64_t fromSummary = 0;        // schemas/channels taken from the summary's intact copy
  bool complete = false;           // the input ended with a valid Footer and nothing failed a check
  std::string stopReason;          // why reading stopped early (empty when complete)
  std::vector<std::string> notes;  // what was damaged, what was kept instead, what was dropped
};

// Keeps every schema, channel, attachment and metadata record, every message of every
// complete chunk and every message outside chunks, in file order; rebuilds chunks, message
// indexes, statistics and the summary. Nothing that failed a check is written: a chunk with a
// bad CRC is dropped; when the data section fails its CRC (Data End), the records outside
// chunks cannot be trusted: a schema or channel is taken from the summary's copy (itself
// checked by the footer's CRC) when there is one, else it is dropped, as are messages,
// metadata and attachments outside chunks; each is reported in `notes`. Fails only if the input is
// not MCAP at all (bad magic) or the output cannot be written.
Result<RecoverResult> recover(const std::string& inPath, const std::string& outPath,
                              const RecoverOptions& options = {});
Result<RecoverResult> recover(const ByteSource& in, std::unique_ptr<ByteSink> out,
                              const RecoverOptions& options = {});

}  // namespace modelcap::bag
