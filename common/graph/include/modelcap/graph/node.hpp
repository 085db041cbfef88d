// A graph node: a name, one event loop (a ZeroMQ poller) running subscription callbacks
// and timers, typed publishers and subscribers, parameters, logging and a clock.
//
// Threading: a node's loop, its callbacks and its publishers belong to the thread that
// created the node (publishing from elsewhere is serialised but not recommended). A
// background thread keeps the node registered with the master (heartbeats, re-registration
// after a master restart) and never touches user code.
#pragma once

#include <google/protobuf/message.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include "graph.pb.h"
#include "modelcap/core/status.hpp"
#include "modelcap/graph/bytes_fields.hpp"
#include "modelcap/graph/names.hpp"
#include "modelcap/graph/type_support.hpp"

namespace modelcap {

enum class Reliability { kReliable, kBestEffort };

// Delivery policy of a topic; publisher and subscriber should agree.
struct QoS {
  Reliability reliability = Reliability::kReliable;
  // Best effort: messages queued per subscriber and per publisher. Depth 1 keeps only the
  // newest message (a live camera stream); with a larger depth the subscriber keeps the
  // newest `depth` of what is waiting, and full queues drop what comes next.
  uint32_t depth = 4;
  // > 0: the publisher keeps its last `latchDepth` messages for subscribers that join later.
  uint32_t latchDepth = 0;

  static QoS reliable() { return {}; }
  static QoS bestEffort(uint32_t depth = 1) { return {Reliability::kBestEffort, depth, 0}; }
  static QoS latched(uint32_t depth = 1) { return {Reliability::kReliable, 4, depth}; }
};

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3 };

struct NodeOptions {
  std::string name;                 // node name (resolved against ns)
  std::string ns = "/";             // namespace prefixed to relative names
  std::string masterAddress;        // empty: $MODELCAP_MASTER or tcp://127.0.0.1:11411
  std::string host;                 // advertised host; empty: $MODELCAP_HOST, else the local
                                    // address of the route to the master (127.0.0.1 for a
                                    // loopback master)
  Remaps remaps;                    // topic remapping, applied after resolution
  int heartbeatPeriodMs = 200;      // how often the node tells the master it is alive
  int heartbeatTimeoutMs = 1500;    // silence after which the master forgets the node
  int masterTimeoutMs = 2000;       // how long advertise/subscribe wait for the master
  int waitForSubscribersMs = 5000;  // reliable: max wait for a known subscriber to connect
  int sendTimeoutMs = 10000;        // reliable: max back-pressure wait for one message
  int sendHwm = 1000;               // messages queued per subscriber at the publisher
  size_t sendBufferBytes = 32u << 20;  // reliable: bytes of large messages (64 KiB and up)
                                    // a publisher has handed to ZeroMQ and not yet written
                                    // out; beyond it publish waits, as at sendHwm
  int recvHwm = 1000;               // messages queued at the subscriber
  int lingerMs = 800;               // best effort: flush time for unsent messages at shutdown
  int reliableLingerMs = 10000;     // reliable: how long an exiting node waits for slow
                                    // subscribers to take what it published (what is still
                                    // unsent then is counted as gaps by the subscribers)
  bool useSimTime = false;          // take now() from /clock instead of the wall clock
  LogLevel logLevel = LogLevel::kInfo;
  bool publishLog = true;           // also publish log records on /log
  bool handleSignals = true;        // SIGINT/SIGTERM stop spin()
  bool quiet = false;               // no log output on stderr below warnings
};

// What a callback learns about a message besides its contents.
struct MessageInfo {
  std::string topic;
  uint64_t publisherId = 0;
  uint64_t seq = 0;
  int64_t publishTimeNs = 0;
  std::string type;
  const msgs::PublisherInfo* publisher = nullptr;  // registration of the sender, when known
  // Subscribed with BorrowBytes: one entry per borrowed field, in the order asked for (empty
  // bytes when the message did not carry it). Valid during the callback only: copy what
  // must outlive it.
  std::vector<BytesField> borrowed;
  // The borrowed bytes of field `number` (empty when not borrowed or not present).
  std::string_view borrowedBytes(int number) const {
    for (const auto& f : borrowed) {
      if (f.number == number) return f.bytes;
    }
    return {};
  }
};

// An undecoded message, for generic tools (echo, recorder).
struct RawMessage {
  MessageInfo info;
  const msgs::Envelope* envelope = nullptr;
  const uint8_t* data = nullptr;  // serialized payload, valid during the callback
  size_t size = 0;
};

struct PublisherCounters {
  uint64_t sent = 0, bytes = 0, sendFailures = 0;
};
struct SubscriberCounters {
  uint64_t received = 0, bytes = 0, gaps = 0, typeErrors = 0, dropped = 0;
};

namespace internal {
class NodeImpl;
class PublisherCore;
class SubscriptionCore;
}  // namespace internal

class RawPublisher {
 public:
  RawPublisher() = default;
  explicit RawPublisher(std::shared_ptr<internal::PublisherCore> core) : core_(std::move(core)) {}
  // Publishes an already-serialized message of the advertised type.
  Status publishSerialized(const std::string& bytes);
  Status publish(const google::protobuf::Message& message);
  // Publishes `message` with the given top-level `bytes` fields taken from the caller's
  // buffers (copied once, into the frame); the message must not set them itself.
  // Subscribers see an ordinary message of the type.
  Status publish(const google::protobuf::Message& message, std::initializer_list<BytesField> fields);
  const std::string& topic() const;
  const std::string& typeName() const;  // the advertised message type
  PublisherCounters counters() const;
  // Subscribers the master told this publisher about that have connected.
  size_t connectedSubscribers() const;
  // Random id of this publisher, and the sequence number of its last message.
  uint64_t id() const;
  uint64_t lastSeq() const;
  explicit operator bool() const { return core_ != nullptr; }

 protected:
  std::shared_ptr<internal::PublisherCore> core_;
};

template <typename T>
class Publisher : public RawPublisher {
 public:
  Publisher() = default;
  explicit Publisher(std::shared_ptr<internal::PublisherCore> core)
      : RawPublisher(std::move(core)) {}
  Status publish(const T& message) { return RawPublisher::publish(message); }
  Status publish(const T& message, std::initializer_list<BytesField> fields) {
    return RawPublisher::publish(message, fields);
  }
};

class Subscription {
 public:
  Subscription() = default;
  explicit Subscription(std::shared_ptr<internal::SubscriptionCore> core)
      : core_(std::move(core)) {}
  const std::string& topic() const;
  SubscriberCounters counters() const;
  size_t connectedPublishers() const;
  // Whether a message from this publisher (PublisherInfo::id) has been delivered.
  bool receivedFrom(uint64_t publisherId) const;
  explicit operator bool() const { return core_ != nullptr; }

 private:
  std::shared_ptr<internal::SubscriptionCore> core_;
};

class Node {
 public:
  // Connects to the master (waiting up to masterTimeoutMs; a node starts without one and
  // registers when it appears). Throws std::runtime_error on an invalid name.
  explicit Node(NodeOptions options);
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  const std::string& name() const;
  const NodeOptions& options() const;

  // Resolves a topic name with the namespace and remaps.
  Result<std::string> resolveTopic(const std::string& topic) const;

  template <typename T>
  Result<Publisher<T>> advertise(const std::string& topic, QoS qos = {}) {
    auto core = advertiseType(topic, typeInfoOf<T>(), qos);
    if (!core) return core.status();
    return Publisher<T>(std::move(*core));
  }
  Result<RawPublisher> advertiseRaw(const std::string& topic, const TypeInfo& type, QoS qos = {});

  template <typename T>
  Result<Subscription> subscribe(const std::string& topic,
                                 std::function<void(const T&, const MessageInfo&)> callback,
                                 QoS qos = {}) {
    return subscribe<T>(topic, std::move(callback), qos, BorrowBytes{});
  }
  // As above, with the `borrow` fields read in place (see BorrowBytes). Each must be a
  // singular `bytes` field of T.
  template <typename T>
  Result<Subscription> subscribe(const std::string& topic,
                                 std::function<void(const T&, const MessageInfo&)> callback,
                                 QoS qos, BorrowBytes borrow) {
    auto cb = [callback = std::move(callback)](const RawMessage& raw,
                                               google::protobuf::Message* scratch) {
      callback(static_cast<const T&>(*scratch), raw.info);
    };
    return subscribeType(topic, &typeInfoOf<T>(), T::default_instance().New(), std::move(cb),
                         nullptr, qos, std::move(borrow));
  }
  // Any type; the payload is handed over undecoded.
  Result<Subscription> subscribeRaw(const std::string& topic,
                                    std::function<void(const RawMessage&)> callback,
                                    QoS qos = {});

  // Calls `callback` every `period` (steady time) from the loop.
  void createTimer(std::chrono::nanoseconds period, std::function<void()> callback);

  // Runs the loop until shutdown() or SIGINT/SIGTERM; returns 0.
  int spin();
  // Runs one round: waits up to timeoutMs for work, handles all that is ready.
  void spinOnce(int timeoutMs);
  // Spins until `done()` or the deadline; true when done() became true.
  bool spinUntil(const std::function<bool()>& done, int timeoutMs);
  void shutdown();
  bool ok() const;

  // Node time in ns: wall clock, or the latest /clock when use_sim_time is set.
  int64_t now() const;

  // Logging with the node name, to stderr and /log.
  void log(LogLevel level, const std::string& text);
  void debug(const std::string& t) { log(LogLevel::kDebug, t); }
  void info(const std::string& t) { log(LogLevel::kInfo, t); }
  void warn(const std::string& t) { log(LogLevel::kWarn, t); }
  void error(const std::string& t) { log(LogLevel::kError, t); }

  // The master's view of the graph.
  Result<msgs::GraphState> queryGraph(int timeoutMs = 2000);
  bool masterConnected() const;

  // True once SIGINT/SIGTERM arrived in this process.
  static bool signalled();

  // Lock-step players only (see lockstep.hpp): tags what this node publishes next with
  // `token` (0: stop tagging), and hands back the messages published under it.
  void setLockstepToken(uint64_t token);
  std::vector<msgs::MessageRef> takeLockstepProduced();

 private:
  using TypedCallback = std::function<void(const RawMessage&, google::protobuf::Message*)>;
  Result<std::shared_ptr<internal::PublisherCore>> advertiseType(const std::string& topic,
                                                                 const TypeInfo& type, QoS qos);
  Result<Subscription> subscribeType(const std::string& topic, const TypeInfo* type,
                                     google::protobuf::Message* scratch, TypedCallback typed,
                                     std::function<void(const RawMessage&)> raw, QoS qos,
                                     BorrowBytes borrow);

  std::unique_ptr<internal::NodeImpl> impl_;
};

}  // namespace modelcap
