// The logic behind `modelcap bag ...`: recording graph messages into MCAP files, describing,
// printing, exporting and recovering them, and playing them back into a graph.
//
// Files use the MCAP Protobuf profile: one channel per (topic, type), schema encoding
// "protobuf" with the publisher's serialized FileDescriptorSet, message encoding "protobuf".
// Times are nanoseconds since the Unix epoch (or sim time).
#pragma once

#include <google/protobuf/message.h>

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "modelcap/bag/io.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/recover.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/graph/dynamic.hpp"

#include "modelcap/graph/lockstep.hpp"
#include "modelcap/graph/node.hpp"

namespace modelcap {
class Node;
}

namespace modelcap::bagtools {

// ---- record ---------------------------------------------------------------------------

// A sink that flushes the wrapped sink after every write. The MCAP writer hands a chunk to
// its sink whole when the chunk is complete, so with this sink every completed chunk is in
// the file: a recorder killed with SIGKILL loses at most the chunk it was filling.
class FlushingSink : public bag::ByteSink {
 public:
  explicit FlushingSink(std::unique_ptr<bag::ByteSink> inner) : inner_(std::move(inner)) {}
  Status write(const void* data, size_t size) override;
  Status flush() override { return inner_->flush(); }
  Status close() override { return inner_->close(); }

 private:
  std::unique_ptr<bag::ByteSink> inner_;
};

struct RecordOptions {
  std::string path;  // output file ("x.mcap")
  bag::Compression compression = bag::Compression::kZstd;
  uint64_t chunkSize = 1ull << 20;  // uncompressed bytes per chunk
  uint64_t splitBytes = 0;          // > 0: x_0.mcap, x_1.mcap, ... of this size
  double fsyncIntervalSec = 0;      // > 0: the file synced to storage this often (WriterOptions)
};

// One message as the graph delivered it.
struct IncomingMessage {
  std::string topic;
  std::string type;               // full Protobuf type name
  std::string descriptorSet;      // the publisher's FileDescriptorSet (may be empty if known)
  uint64_t seq = 0;               // envelope sequence number
  int64_t publishTimeNs = 0;      // envelope publish time
  int64_t receiveTimeNs = 0;      // recorder clock at reception (becomes the log time)
  const uint8_t* data = nullptr;  // serialized payload
  size_t size = 0;
};

// A message as a subscribeRaw callback received it, stamped `receiveTimeNs` (the node clock).
IncomingMessage incomingFrom(const RawMessage& message, int64_t receiveTimeNs);

// The `header.stamp_ns` of a message whose type has a `header` message field with an int64
// `stamp_ns` (the modelcap convention); nullopt when the type has none.
std::optional<int64_t> headerStampNs(const google::protobuf::Message& message);

// Writes graph messages to an MCAP file. Log time = receive time; publish time = the
// message's header.stamp_ns when the type has one and it is non-zero, else the envelope
// publish time; sequence = envelope seq (truncated to 32 bits).
class BagRecorder {
 public:
  struct TopicStats {
    std::string type;
    uint64_t messages = 0;
    uint64_t bytes = 0;  // payload bytes
  };

  static Result<std::unique_ptr<BagRecorder>> open(const RecordOptions& options);
  ~BagRecorder();

  Status write(const IncomingMessage& message);
  // Closes the open chunk and writes it to the file, if messages arrived since the last
  // flush: a recorder that flushes every second loses at most a second of a slow topic.
  Status flush();
  // Finishes the file(s) (summary, footer).
  Status close();

  const std::map<std::string, TopicStats>& topics() const { return topics_; }
  // Paths written (one unless split).
  const std::vector<std::string>& files() const { return paths_; }
  uint64_t totalMessages() const { return total_; }

 private:
  BagRecorder() = default;
  struct TypeState {
    bool known = false;
    bool hasStamp = false;
  };
  RecordOptions options_;
  std::unique_ptr<bag::McapWriter> writer_;
  std::shared_ptr<std::vector<std::string>> pathsShared_;
  std::vector<std::string> paths_;
  DynamicTypes types_;
  std::map<std::string, TypeState> typeStates_;
  std::map<std::pair<std::string, std::string>, uint16_t> channels_;  // (topic, type) -> id
  std::map<std::string, TopicStats> topics_;
  uint64_t total_ = 0;
  bool dirty_ = false;
  bool closed_ = false;
};

// ---- Foxglove ---------------------------------------------------------------------------

// Foxglove's Image and 3D panels show only Foxglove's own schemas. For each recorded message
// of a type people look at, the Foxglove messages that show it, on a topic beside it
// (/foxglove + its topic):
//   modelcap.msgs.Image (png, jpeg)        -> foxglove.CompressedImage
//   modelcap.msgs.Image (bgr8, mono8, ...) -> foxglove.RawImage
//   modelcap.msgs.Silhouette (its mask)    -> foxglove.CompressedImage (png)
//   modelcap.msgs.CameraCalibration       -> foxglove.CameraCalibration, and the camera's
//                                            pose on /foxglove/tf (foxglove.FrameTransforms):
//                                            "world" (+Z up) -> "studio" (modelcap's world,
//                                            +Y up) -> the view's optical frame
// Other types give nothing; a message that does not parse gives nothing.
struct FoxgloveMessage {
  std::string topic;
  const TypeInfo* type = nullptr;
  std::string bytes;
};
std::vector<FoxgloveMessage> toFoxglove(const IncomingMessage& message);
inline constexpr const char* kFoxglovePrefix = "/foxglove";
inline constexpr const char* kFoxgloveTfTopic = "/foxglove/tf";
inline constexpr const char* kFoxgloveStudioFrame = "studio";

// Writes `message` and, when `foxglove`, its Foxglove messages (same log time).
Status writeWithFoxglove(BagRecorder& recorder, const IncomingMessage& message, bool foxglove);

// `bag export IN --format foxglove --out OUT`: OUT holds every message of IN and beside them
// their Foxglove messages. Returns the number of Foxglove messages added.
Result<uint64_t> exportFoxglove(const std::string& in, const std::string& out);

// Paths of split file `index` for a base path: dir/foo.mcap -> dir/foo_<index>.mcap.
std::string splitPath(const std::string& base, int index);

// ---- inspect --------------------------------------------------------------------------

// Human-readable description for `bag info`. Files without a summary are scanned (and the
// text says so). Damaged files fail with the offset and what the damage is.
Result<std::string> describeBag(const std::string& path);

// Prints messages in log-time order, decoded with their schema: Protobuf text (a "# topic"
// line before each) or, with json, one object per line:
// {"topic":..,"log_time_ns":..,"publish_time_ns":..,"sequence":..,"type":..,"message":{..}}.
// A message without a Protobuf schema (another writer's JSON, ROS or schemaless channel) is
// printed undecoded: "message":null and "undecoded":{"message_encoding","bytes","reason"}.
// `topics` empty = all. Returns the number printed.
Result<uint64_t> catBag(const std::string& path, const std::set<std::string>& topics, bool json,
                        std::FILE* out);

// True when a type looks like an image: it has `width`, `height` (integers), `encoding`
// (string) and `data` (bytes) fields, e.g. modelcap.msgs.Image.
bool looksLikeImage(const google::protobuf::Descriptor* descriptor);
// Writes an image-like message as PNG. Encodings: mono8, mono16, rgb8, bgr8, rgba8, bgra8
// (also 8UC1/8UC3/8UC4/16UC1). Row stride from a `step` field when present and non-zero.
Status writeImagePng(const google::protobuf::Message& image, const std::string& path);

struct ExportResult {
  uint64_t messages = 0;
  uint64_t images = 0;  // PNG files written
  std::string jsonlPath;
};
// Exports one topic into `outDir` (created): <topic>.jsonl with one JSON line per message as
// catBag prints them; image-like messages also become <topic>_<NNNNNN>.png and their JSON
// line carries "image":"<file name>" and an emptied `data` field.
Result<ExportResult> exportTopic(const std::string& path, const std::string& topic,
                                 const std::string& outDir);

// `bag verify`: reads every record front to back, checks every CRC (chunks, data section,
// summary, attachments), and decodes every message with its channel's schema (Protobuf; other
// encodings are counted, not decoded), then checks the summary (when there is one) against
// what the data holds: message counts per channel, chunk indexes. `problems` empty = sound.
struct VerifyReport {
  uint64_t records = 0, chunks = 0, messages = 0, decoded = 0, undecodable = 0;
  std::vector<std::string> problems;  // each with its offset
  std::string text;                   // what was checked, for people
};
Result<VerifyReport> verifyBag(const std::string& path);

// Rewrites a damaged file and describes what was kept and dropped.
Result<std::string> recoverBag(const std::string& in, const std::string& out,
                               bag::Compression compression = bag::Compression::kZstd);

// ---- play -----------------------------------------------------------------------------

// When each message goes out. The player calls begin() at the start of every pass over the
// bag, wait() before each message and published() after it. Strategies: RatePacing (log
// time / rate); a lock-step strategy can wait for acknowledgements in published().
class PacingStrategy {
 public:
  virtual ~PacingStrategy() = default;
  // Once, after every topic is advertised and before the first message.
  virtual Status prepare(Node& node, const std::vector<std::string>& topics) {
    (void)node;
    (void)topics;
    return Status::ok();
  }
  virtual void begin(uint64_t firstLogTimeNs) = 0;
  // Blocks until the message logged at `logTimeNs` is due, spinning `node` meanwhile.
  // Returns false when playing should stop (node shut down, signal).
  virtual bool wait(uint64_t logTimeNs, Node& node) = 0;
  // Sends one message (the default publishes it; lock-step waits for the graph after it).
  virtual Status send(RawPublisher& publisher, const std::string& bytes, Node& node) {
    (void)node;
    return publisher.publishSerialized(bytes);
  }
  // Sends a /clock update; false from wantsClock() skips unchanged times.
  virtual Status sendClock(RawPublisher& publisher, const google::protobuf::Message& clock,
                           Node& node) {
    (void)node;
    return publisher.publish(clock);
  }
  virtual bool clockEveryMessage() const { return true; }
  virtual void published(uint64_t logTimeNs, Node& node) {
    (void)logTimeNs;
    (void)node;
  }
  // After the last message of a pass: whatever is still in flight.
  virtual Status finish(Node& node) {
    (void)node;
    return Status::ok();
  }
};

// Lock-step: waits until the graph is wired (every expected node registered and spinning,
// every subscriber connected), then hands out each message (and each /clock change) only
// when the graph has finished with the previous one (see modelcap/graph/lockstep.hpp).
class LockstepPacing : public PacingStrategy {
 public:
  LockstepPacing(LockstepCoordinator& coordinator, int stepTimeoutMs)
      : coordinator_(coordinator), stepTimeoutMs_(stepTimeoutMs) {}
  // Nodes that must be up before the first message, and how long to wait for them.
  void expectNodes(std::vector<std::string> nodes, int timeoutMs) {
    nodes_ = std::move(nodes);
    startTimeoutMs_ = timeoutMs;
  }
  // Consecutive messages of one type with equal log times (a frame set's images) go out
  // as one step, so the graph works on them at once: the output is still fixed when every
  // node's output is independent of the order of one step's messages (nodes that wait for
  // whole frame sets), which is for the user to know; off, every message is its own step.
  void groupFrameSets(bool on) { groupFrameSets_ = on; }
  Status prepare(Node& node, const std::vector<std::string>& topics) override;
  void begin(uint64_t) override {}
  bool wait(uint64_t logTimeNs, Node& node) override;
  Status send(RawPublisher& publisher, const std::string& bytes, Node& node) override;
  Status sendClock(RawPublisher& publisher, const google::protobuf::Message& clock,
                   Node& node) override;
  bool clockEveryMessage() const override { return false; }
  Status finish(Node& node) override;

 private:
  LockstepCoordinator& coordinator_;
  int stepTimeoutMs_;
  bool groupFrameSets_ = false;
  uint64_t nextLogTimeNs_ = 0;   // of the message about to be sent
  uint64_t groupLogTimeNs_ = 0;  // of the open group
  std::string groupType_;
  std::vector<std::string> nodes_;
  int startTimeoutMs_ = 30000;
};

// Paces by log time: a message logged t after the first goes out t / rate after begin()
// (steady clock). rate <= 0: as fast as possible.
class RatePacing : public PacingStrategy {
 public:
  explicit RatePacing(double rate) : rate_(rate) {}
  void begin(uint64_t firstLogTimeNs) override;
  bool wait(uint64_t logTimeNs, Node& node) override;

 private:
  double rate_;
  uint64_t first_ = 0;
  int64_t startSteadyNs_ = 0;
};

struct PlayProgress {
  uint64_t published = 0;
  uint64_t logTimeNs = 0;  // of the last message
  uint64_t startNs = 0;    // range played
  uint64_t endNs = 0;
  int pass = 0;
};

struct PlayOptions {
  std::string path;
  std::set<std::string> topics;                       // recorded names; empty = all
  double startS = 0;                                  // offset from the bag's first message
  double durationS = 0;                               // 0 = to the end
  bool loop = false;                                  // until the node stops
  bool clock = false;                                 // publish modelcap.msgs.Clock on /clock
  std::map<std::string, std::string> remaps;          // recorded topic -> published topic
  int waitSubscribersMs = 2000;                       // bounded wait for a subscriber per topic
  std::function<void(const PlayProgress&)> progress;  // called after each message
};

struct PlayResult {
  uint64_t published = 0;
  std::map<std::string, uint64_t> perTopic;  // published topic -> count
  std::vector<std::string> warnings;         // topics without subscribers, ...
};

// Opens the bag, advertises each played topic with its recorded type (TypeInfo of the type
// built from the schema's descriptor set, so schema hashes equal the compiled-in types'),
// waits for subscribers, then publishes in log-time order as `pacing` says.
Result<PlayResult> playBag(Node& node, const PlayOptions& options, PacingStrategy& pacing);

// "FROM:=TO" -> (FROM, TO).
Result<std::pair<std::string, std::string>> parseRemap(const std::string& text);

// Formats ns since the epoch as "2026-12-13T15:30:44.123456789Z".
std::string formatTime(uint64_t ns);

}  // namespace modelcap::bagtools
