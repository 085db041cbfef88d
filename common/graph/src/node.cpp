#include "modelcap/graph/node.hpp"

#include <arpa/inet.h>
#include <dirent.h>
#include <netdb.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include <google/protobuf/io/coded_stream.h>

#include "frame_pool.hpp"
#include "internal.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/master.hpp"

namespace modelcap {
namespace internal {

namespace {
std::atomic<bool> g_signalled{false};
extern "C" void onSignal(int) { g_signalled.store(true); }

void installSignalHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction sa;
    std::memset(&sa, 0, sizeof sa);
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: a blocking poll returns EINTR and sees the flag
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
  });
}

// The address other machines reach this one at: the local end of a route to the master
// (a UDP "connect" sends nothing). A loopback master, or no route, gives 127.0.0.1.
std::string localAddressTowards(const std::string& master) {
  const std::string prefix = "tcp://";
  if (master.rfind(prefix, 0) != 0) return "127.0.0.1";
  std::string hostPort = master.substr(prefix.size());
  auto colon = hostPort.rfind(':');
  std::string host = colon == std::string::npos ? hostPort : hostPort.substr(0, colon);
  if (host.empty() || host == "localhost" || host.rfind("127.", 0) == 0 || host == "*") return "127.0.0.1";
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  if (getaddrinfo(host.c_str(), "9", &hints, &res) != 0 || !res) return "127.0.0.1";
  std::string out = "127.0.0.1";
  int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd >= 0 && connect(fd, res->ai_addr, res->ai_addrlen) == 0) {
    sockaddr_in local{};
    socklen_t len = sizeof local;
    char buf[INET_ADDRSTRLEN];
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len) == 0 &&
        inet_ntop(AF_INET, &local.sin_addr, buf, sizeof buf)) {
      out = buf;
    }
  }
  if (fd >= 0) close(fd);
  freeaddrinfo(res);
  return out;
}

std::string hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

msgs::QoS toMsg(const QoS& q) {
  msgs::QoS m;
  m.set_reliability(q.reliability == Reliability::kReliable ? msgs::RELIABLE : msgs::BEST_EFFORT);
  m.set_depth(q.depth);
  m.set_latch_depth(q.latchDepth);
  return m;
}

using LogFn = std::function<void(LogLevel, const std::string&)>;

// Removes the IPC socket files that processes of this user left behind when they were
// killed (a file is named "<pid>-<publisher id>.ipc"; one whose process is gone is stale).
// Once per process, before its first IPC bind.
void sweepStaleIpcFiles(const std::string& dir) {
  static std::once_flag once;
  std::call_once(once, [&dir] {
    DIR* d = opendir(dir.c_str());
    if (!d) return;
    while (const dirent* e = readdir(d)) {
      const std::string name = e->d_name;
      const auto dash = name.find('-');
      if (dash == std::string::npos || dash == 0 || name.size() < 4 ||
          name.compare(name.size() - 4, 4, ".ipc") != 0 ||
          name.find_first_not_of("0123456789") != dash) {
        continue;
      }
      const long pid = std::strtol(name.c_str(), nullptr, 10);
      if (pid > 0 && kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
        (void)unlink((dir + "/" + name).c_str());
      }
    }
    closedir(d);
  });
}
}  // namespace

// ---- Publisher ---------------------------------------------------------------------------

class PublisherCore {
 public:
  PublisherCore(zmq::context_t& ctx, const NodeOptions& opts, std::string topic, TypeInfo type,
                QoS qos, std::string node, LogFn log, LockstepContext* lockstep,
                std::function<int64_t()> clock)
      : clock_(std::move(clock)),
        lockstep_(LockstepContext::excluded(topic) ? nullptr : lockstep),
        topic_(std::move(topic)),
        type_(std::move(type)),
        qos_(qos),
        node_(std::move(node)),
        opts_(opts),
        log_(std::move(log)),
        id_(randomId()),
        xpub_(ctx, zmq::socket_type::xpub),
        pool_(FramePool::create(64, opts.sendBufferBytes, opts.sendBufferBytes)) {
    msgs::Envelope constant;  // fields 1-3; seq, time and token follow per message
    constant.set_type(type_.name);
    constant.set_schema_hash(type_.schemaHash);
    constant.set_publisher_id(id_);
    envPrefix_ = constant.SerializeAsString();
    xpub_.set(zmq::sockopt::xpub_verbose, 1);
    xpub_.set(zmq::sockopt::linger, qos_.reliability == Reliability::kReliable
                                        ? opts.reliableLingerMs
                                        : opts.lingerMs);
    if (qos_.reliability == Reliability::kReliable) {
      xpub_.set(zmq::sockopt::xpub_nodrop, 1);
      xpub_.set(zmq::sockopt::sndhwm, opts.sendHwm);
      xpub_.set(zmq::sockopt::sndtimeo, opts.sendTimeoutMs);
    } else {
      xpub_.set(zmq::sockopt::sndhwm, static_cast<int>(std::max<uint32_t>(1, qos_.depth)));
    }
  }

  ~PublisherCore() {
    // Connected peers keep their connections; new ones find no file and take TCP.
    if (!ipcPath_.empty()) (void)unlink(ipcPath_.c_str());
  }
  PublisherCore(const PublisherCore&) = delete;
  PublisherCore& operator=(const PublisherCore&) = delete;

  Status bind(const std::string& host) {
    const char* bindEnv = std::getenv("MODELCAP_BIND");
    std::string bindHost = bindEnv && *bindEnv ? bindEnv
                           : (host == "127.0.0.1" || host == "localhost") ? "127.0.0.1"
                                                                           : "*";
    try {
      xpub_.bind(str("tcp://", bindHost, ":*"));
      std::string ep = xpub_.get(zmq::sockopt::last_endpoint);
      tcp_ = str("tcp://", host, ":", ep.substr(ep.rfind(':') + 1));
    } catch (const zmq::error_t& e) {
      return unavailable(str("cannot bind a TCP endpoint on '", bindHost, "' for ", topic_, ": ",
                             e.what(), " (check MODELCAP_HOST / MODELCAP_BIND)"));
    }
    std::string dir = ipcDir();
    mkdir(dir.c_str(), 0700);
    sweepStaleIpcFiles(dir);
    std::string path = str(dir, "/", getpid(), "-", hex(id_), ".ipc");
    try {
      xpub_.bind("ipc://" + path);
      ipc_ = "ipc://" + path;
      ipcPath_ = path;
    } catch (const zmq::error_t&) {
      ipc_.clear();  // TCP still works; IPC is an optimisation for peers on this host
    }
    return Status::ok();
  }

  msgs::PublisherInfo info() const {
    msgs::PublisherInfo i;
    i.set_id(id_);
    i.set_topic(topic_);
    i.set_type(type_.name);
    i.set_schema_hash(type_.schemaHash);
    i.set_node(node_);
    i.set_host_id(hostId());
    i.set_tcp_endpoint(tcp_);
    i.set_ipc_endpoint(ipc_);
    i.set_descriptor_set(type_.descriptorSet);
    *i.mutable_qos() = toMsg(qos_);
    return i;
  }

  const std::string& topic() const { return topic_; }
  const TypeInfo& type() const { return type_; }
  uint64_t id() const { return id_; }
  void* handle() { return xpub_.handle(); }
  int64_t now() const { return clock_(); }

  // Builds one frame: header, envelope, payload written in place by `write`.
  template <typename WriteFn>
  Status publishWith(size_t payloadSize, WriteFn write, int64_t nowNs) {
    std::lock_guard<std::mutex> lock(socketMutex_);
    if (closed_) return failedPrecondition(str("publisher on ", topic_, " is closed"));
    if (needWait_.load(std::memory_order_acquire)) waitForSubscribers();
    // Large frames: at most sendBufferBytes in flight, so their buffers are reused warm.
    using google::protobuf::io::CodedOutputStream;
    const size_t maxEnvSize = envPrefix_.size() + 1 + 10 + 1 + 10 + 1 + 8;
    if (qos_.reliability == Reliability::kReliable &&
        !pool_->waitForRoom(kFrameHeader + maxEnvSize + payloadSize, qos_.latchDepth,
                            std::chrono::milliseconds(opts_.sendTimeoutMs))) {
      ++failures_;
      return timeoutError(str("publish on ", topic_, " waited ", opts_.sendTimeoutMs,
                              " ms for a slow subscriber; the message was not sent"));
    }
    // The envelope: its constant fields were serialized once (envPrefix_); the others are
    // appended in field order, so the bytes equal Envelope::SerializeAsString().
    const uint64_t seq = seq_ + 1;
    const uint64_t stamp = static_cast<uint64_t>(nowNs);  // int64 on the wire: two's complement
    const uint64_t token = lockstep_ ? lockstep_->token : 0;
    if (token) {
      msgs::MessageRef& ref = lockstep_->produced.emplace_back();
      ref.set_publisher_id(id_);
      ref.set_seq(seq);
      ref.set_topic(topic_);
    }
    const size_t envSize = envPrefix_.size() + 1 + CodedOutputStream::VarintSize64(seq) +
                           (stamp ? 1 + CodedOutputStream::VarintSize64(stamp) : 0) +
                           (token ? 1 + 8 : 0);
    zmq::message_t frame = pool_->make(kFrameHeader + envSize + payloadSize);
    auto* p = static_cast<uint8_t*>(frame.data());
    p[0] = kFrameMagic;
    p[1] = kFrameVersion;
    p[2] = static_cast<uint8_t>(envSize & 0xff);
    p[3] = static_cast<uint8_t>(envSize >> 8);
    uint8_t* e = p + kFrameHeader;
    std::memcpy(e, envPrefix_.data(), envPrefix_.size());
    e += envPrefix_.size();
    *e++ = (msgs::Envelope::kSeqFieldNumber << 3) | 0;  // varint
    e = CodedOutputStream::WriteVarint64ToArray(seq, e);
    if (stamp) {
      *e++ = (msgs::Envelope::kPublishTimeNsFieldNumber << 3) | 0;
      e = CodedOutputStream::WriteVarint64ToArray(stamp, e);
    }
    if (token) {
      *e++ = (msgs::Envelope::kLockstepTokenFieldNumber << 3) | 1;  // fixed64
      e = CodedOutputStream::WriteLittleEndian64ToArray(token, e);
    }
    write(p + kFrameHeader + envSize);
    ++seq_;
    seqShared_.store(seq_, std::memory_order_relaxed);
    if (qos_.latchDepth > 0) {
      history_.emplace_back();
      history_.back().copy(frame);
      while (history_.size() > qos_.latchDepth) history_.pop_front();
    }
    return sendFrame(frame, payloadSize);
  }

  void addExpected(uint64_t subscriberId) {
    if (qos_.reliability == Reliability::kBestEffort) return;  // best effort never waits
    std::lock_guard<std::mutex> lock(expectMutex_);
    if (present_.count(subscriberId)) return;
    expected_[subscriberId] = steadyNowMs() + opts_.waitForSubscribersMs;
    needWait_.store(true, std::memory_order_release);
  }
  void removeExpected(uint64_t subscriberId) {
    std::lock_guard<std::mutex> lock(expectMutex_);
    expected_.erase(subscriberId);
    needWait_.store(!expected_.empty(), std::memory_order_release);
  }
  size_t connected() {
    readSubscriptionsIfIdle();
    std::lock_guard<std::mutex> lock(expectMutex_);
    return std::max(present_.size(), emptySubscriptions_);
  }

  // Reads subscription messages: presence tokens, and re-sends the latched history.
  void processSubscriptions() {
    std::lock_guard<std::mutex> lock(socketMutex_);
    drainLocked();
  }

  // Only a latched publisher has to answer a subscription at once (with its history), so
  // only latched publishers are in the node loop's poll set: each socket there costs every
  // round of the loop a few system calls. The others read their subscriptions when they
  // wait for subscribers, when asked how many are connected, and with every heartbeat.
  bool polled() const { return qos_.latchDepth > 0; }
  // Reads subscriptions unless a publish holds the socket (it may wait for back-pressure).
  void readSubscriptionsIfIdle() {
    std::unique_lock<std::mutex> lock(socketMutex_, std::try_to_lock);
    if (lock.owns_lock()) drainLocked();
  }

  void close() {
    std::lock_guard<std::mutex> lock(socketMutex_);
    if (closed_) return;
    closed_ = true;
    // End of stream: subscribers disconnect once every earlier message has arrived.
    msgs::Envelope env;
    env.set_type(type_.name);
    env.set_publisher_id(id_);
    env.set_seq(seq_);
    std::string e = env.SerializeAsString();
    zmq::message_t frame(kFrameHeader + e.size());
    auto* p = static_cast<uint8_t*>(frame.data());
    p[0] = kFrameEnd;
    p[1] = kFrameVersion;
    p[2] = static_cast<uint8_t>(e.size() & 0xff);
    p[3] = static_cast<uint8_t>(e.size() >> 8);
    std::memcpy(p + kFrameHeader, e.data(), e.size());
    // Behind its data: a reliable stream's end waits for room as its messages did.
    const bool reliable = qos_.reliability == Reliability::kReliable;
    try {
      xpub_.set(zmq::sockopt::sndtimeo, reliable ? opts_.reliableLingerMs : std::min(opts_.lingerMs, 500));
      (void)xpub_.send(frame, zmq::send_flags::none);
    } catch (const zmq::error_t&) {
    }
  }

  // After close(), for a reliable publisher: waits until every subscriber that announced
  // itself (its presence token) has taken the stream up to its end and let go (a subscriber
  // disconnects on reading the end of stream, and ZeroMQ tells the publisher by dropping its
  // token), or until `deadlineMs` (steady). Data a closing connection still holds is
  // dropped by ZeroMQ at the receiver, so this, not the socket's linger, is what makes a
  // node that exits deliver what it published. Returns false at the deadline.
  bool awaitTaken(int64_t deadlineMs) {
    if (qos_.reliability != Reliability::kReliable) return true;
    std::lock_guard<std::mutex> lock(socketMutex_);
    while (true) {
      drainLocked();
      {
        std::lock_guard<std::mutex> e(expectMutex_);
        if (present_.empty()) return true;
      }
      const int64_t now = steadyNowMs();
      if (now >= deadlineMs) return false;
      zmq::pollitem_t item{xpub_.handle(), 0, ZMQ_POLLIN, 0};
      zmq_poll(&item, 1, static_cast<long>(std::min<int64_t>(deadlineMs - now, 50)));
    }
  }

  void counters(msgs::PublisherStats& s) const {
    s.set_id(id_);
    s.set_sent(sent_.load());
    s.set_bytes(bytes_.load());
    s.set_send_failures(failures_.load());
    s.set_last_seq(seqShared_.load(std::memory_order_relaxed));
    std::lock_guard<std::mutex> lock(expectMutex_);
    s.set_connected(static_cast<uint32_t>(present_.size()));
  }
  uint64_t lastSeq() {
    std::lock_guard<std::mutex> lock(socketMutex_);
    return seq_;
  }
  PublisherCounters counters() const { return {sent_.load(), bytes_.load(), failures_.load()}; }

 private:
  Status sendFrame(zmq::message_t& frame, size_t payloadSize) {
    try {
      auto flags = qos_.reliability == Reliability::kReliable ? zmq::send_flags::none
                                                              : zmq::send_flags::dontwait;
      if (!xpub_.send(frame, flags)) {
        ++failures_;
        if (qos_.reliability == Reliability::kBestEffort) return Status::ok();  // by design
        return timeoutError(str("publish on ", topic_, " waited ", opts_.sendTimeoutMs,
                                " ms for a slow subscriber; the message was not sent"));
      }
    } catch (const zmq::error_t& e) {
      ++failures_;
      return internalError(str("publish on ", topic_, " failed: ", e.what()));
    }
    ++sent_;
    bytes_ += payloadSize;
    return Status::ok();
  }

  void drainLocked() {
    while (true) {
      zmq::message_t m;
      auto got = xpub_.recv(m, zmq::recv_flags::dontwait);
      if (!got) break;
      if (m.size() < 1) continue;
      const char* d = static_cast<const char*>(m.data());
      bool subscribe = d[0] == 1;
      std::string topic(d + 1, m.size() - 1);
      if (topic.empty()) {
        // A data subscription: counts conflating (tokenless) subscribers.
        std::lock_guard<std::mutex> lock(expectMutex_);
        emptySubscriptions_ = subscribe ? emptySubscriptions_ + 1 : 0;
        continue;
      }
      if (topic[0] != kTokenPrefix) continue;
      uint64_t sid = 0;
      const char* first = topic.data() + 5;
      const char* last = topic.data() + topic.size();
      auto [end, ec] = std::from_chars(first, last, sid);
      if (ec != std::errc() || end != last) continue;
      {
        std::lock_guard<std::mutex> lock(expectMutex_);
        if (subscribe) {
          present_.insert(sid);
          expected_.erase(sid);
        } else {
          present_.erase(sid);
        }
        needWait_.store(!expected_.empty(), std::memory_order_release);
      }
      if (subscribe && !history_.empty()) {
        for (auto& h : history_) {
          zmq::message_t copy;
          copy.copy(h);
          try {
            (void)xpub_.send(copy, zmq::send_flags::none);
          } catch (const zmq::error_t&) {
          }
        }
      }
    }
  }

  void waitForSubscribers() {
    while (true) {
      drainLocked();
      int64_t now = steadyNowMs();
      int64_t nearest = 0;
      {
        std::lock_guard<std::mutex> lock(expectMutex_);
        for (auto it = expected_.begin(); it != expected_.end();) {
          if (now >= it->second) {
            log_(LogLevel::kWarn, str("a subscriber of ", topic_, " did not connect within ",
                                      opts_.waitForSubscribersMs,
                                      " ms; publishing without waiting for it"));
            it = expected_.erase(it);
          } else {
            nearest = nearest == 0 ? it->second : std::min(nearest, it->second);
            ++it;
          }
        }
        if (expected_.empty()) {
          needWait_.store(false, std::memory_order_release);
          return;
        }
      }
      zmq::pollitem_t item{xpub_.handle(), 0, ZMQ_POLLIN, 0};
      zmq_poll(&item, 1, static_cast<long>(std::clamp<int64_t>(nearest - now, 1, 20)));
    }
  }

  std::function<int64_t()> clock_;  // the node's clock (sim time on replay)
  LockstepContext* lockstep_;
  std::string topic_;
  TypeInfo type_;
  QoS qos_;
  std::string node_;
  const NodeOptions& opts_;
  LogFn log_;
  uint64_t id_;
  std::mutex socketMutex_;
  zmq::socket_t xpub_;
  std::string tcp_, ipc_;
  std::string ipcPath_;  // the socket file this publisher created; removed when it goes
  uint64_t seq_ = 0;
  std::atomic<uint64_t> seqShared_{0};  // seq_ for the heartbeat's counters
  bool closed_ = false;
  std::deque<zmq::message_t> history_;
  std::shared_ptr<FramePool> pool_;  // large frames, reused
  std::string envPrefix_;  // the serialized constant part of every envelope
  mutable std::mutex expectMutex_;
  std::map<uint64_t, int64_t> expected_;  // subscriber id -> wait deadline (steady ms)
  std::set<uint64_t> present_;
  size_t emptySubscriptions_ = 0;
  std::atomic<bool> needWait_{false};
  std::atomic<uint64_t> sent_{0}, bytes_{0}, failures_{0};
};

// ---- Subscription ------------------------------------------------------------------------

class SubscriptionCore {
 public:
  using Typed = std::function<void(const RawMessage&, google::protobuf::Message*)>;
  using Raw = std::function<void(const RawMessage&)>;

  // Called after a callback handled a message that carried a lockstep token.
  using LockstepDone = std::function<void(const msgs::Envelope&, const std::string& topic,
                                          uint64_t subscriberId)>;

  SubscriptionCore(zmq::context_t& ctx, const NodeOptions& opts, std::string topic,
                   const TypeInfo* type, google::protobuf::Message* scratch, Typed typed, Raw raw,
                   QoS qos, std::vector<int> borrow, std::string node, LogFn log,
                   LockstepContext* lockstep, LockstepDone lockstepDone)
      : lockstep_(lockstep),
        lockstepDone_(std::move(lockstepDone)),
        topic_(std::move(topic)),
        type_(type),
        scratch_(scratch),
        typed_(std::move(typed)),
        raw_(std::move(raw)),
        qos_(qos),
        borrow_(std::move(borrow)),
        node_(std::move(node)),
        log_(std::move(log)),
        id_(randomId()),
        sub_(ctx, zmq::socket_type::sub) {
    sub_.set(zmq::sockopt::linger, 0);
    int hwm = qos_.reliability == Reliability::kReliable
                  ? opts.recvHwm
                  : static_cast<int>(std::max<uint32_t>(1, qos_.depth));
    sub_.set(zmq::sockopt::rcvhwm, hwm);
    // Depth 1 is "the newest frame wins" at the transport itself: ZeroMQ keeps only the
    // last message that arrived (frames are single-part, as CONFLATE requires).
    const bool conflate = qos_.reliability == Reliability::kBestEffort && qos_.depth <= 1;
    if (conflate) sub_.set(zmq::sockopt::conflate, 1);
    sub_.set(zmq::sockopt::reconnect_ivl, 100);
    sub_.set(zmq::sockopt::reconnect_ivl_max, 2000);
    // Data first, then the presence token: the publisher sees the token only after the
    // data subscription is in place on that connection. A conflating socket also
    // conflates its subscriptions, so it sends the data subscription alone (best effort
    // never waits for presence).
    sub_.set(zmq::sockopt::subscribe, "");
    if (!conflate) sub_.set(zmq::sockopt::subscribe, subscriberToken(id_));
  }

  ~SubscriptionCore() { delete scratch_; }

  msgs::SubscriberInfo info() const {
    msgs::SubscriberInfo i;
    i.set_id(id_);
    i.set_topic(topic_);
    i.set_type(type_ ? type_->name : "*");
    i.set_node(node_);
    *i.mutable_qos() = toMsg(qos_);
    return i;
  }

  const std::string& topic() const { return topic_; }
  void* handle() { return sub_.handle(); }

  void connectTo(const msgs::PublisherInfo& pub) {
    auto it = peers_.find(pub.id());
    if (it != peers_.end()) {
      it->second.info = pub;
      it->second.downSinceMs = -1;
      return;
    }
    const char* transport = std::getenv("MODELCAP_TRANSPORT");  // "tcp" forces TCP
    bool local = !(transport && std::string(transport) == "tcp") && pub.host_id() == hostId() &&
                 !pub.ipc_endpoint().empty() &&
                 access(pub.ipc_endpoint().substr(6).c_str(), F_OK) == 0;
    std::string ep = local ? pub.ipc_endpoint() : pub.tcp_endpoint();
    try {
      sub_.connect(ep);
    } catch (const zmq::error_t& e) {
      log_(LogLevel::kError, str("cannot connect to publisher of ", topic_, " at '", ep, "': ",
                                 e.what()));
      return;
    }
    Peer peer;
    peer.info = pub;
    peer.endpoint = ep;
    if (type_ && (pub.type() != type_->name || pub.schema_hash() != type_->schemaHash)) {
      peer.warned = true;
      log_(LogLevel::kError, typeMismatch(pub.type(), pub.schema_hash(), pub.node()));
    }
    peers_.emplace(pub.id(), std::move(peer));
  }

  // The master says the publisher is gone; `finalSeq` is the last sequence number it sent
  // (0: unknown).
  void publisherDown(uint64_t id, uint64_t finalSeq) {
    auto it = peers_.find(id);
    if (it == peers_.end()) return;
    if (it->second.downSinceMs < 0) it->second.downSinceMs = steadyNowMs();
    it->second.finalSeq = std::max(it->second.finalSeq, finalSeq);
  }

  // Publishers that went away without an end-of-stream: once nothing more has come from one
  // for kTailGraceMs, the messages up to its final sequence number that never arrived are
  // counted as gaps (a stream's lost tail is a loss like any other); it is disconnected then,
  // or 10 s after it went down.
  void cleanup(int64_t nowMs) {
    constexpr int64_t kTailGraceMs = 2000;
    for (auto it = peers_.begin(); it != peers_.end();) {
      Peer& p = it->second;
      if (p.downSinceMs < 0) {
        ++it;
        continue;
      }
      auto seen = lastSeq_.find(it->first);
      const uint64_t last = seen == lastSeq_.end() ? 0 : seen->second;
      const bool quiet = nowMs - std::max(p.downSinceMs, p.lastArrivalMs) > kTailGraceMs;
      // Only a stream this subscriber was receiving: one that ended before it joined lost
      // nothing of it.
      const bool tailLost = quiet && last != 0 && p.finalSeq > last;
      if (tailLost) {
        gaps_ += p.finalSeq - last;
        log_(LogLevel::kWarn,
             str(topic_, ": the publisher on ", p.info.node(), " ended at message ", p.finalSeq,
                 " but the last that arrived here is ", last, ": ", p.finalSeq - last,
                 " counted as gaps (its node exited before this subscriber took them)"));
      }
      if (tailLost || nowMs - p.downSinceMs > 10000) {
        disconnect(p.endpoint);
        lastSeq_.erase(it->first);
        it = peers_.erase(it);
      } else {
        ++it;
      }
    }
  }

  size_t connectedPublishers() const { return peers_.size(); }
  bool receivedFrom(uint64_t publisherId) const {
    auto it = lastSeq_.find(publisherId);
    return it != lastSeq_.end() && it->second > 0;
  }

  bool reliable() const { return qos_.reliability == Reliability::kReliable; }

  // Reads what is waiting (at most `budget` messages) and hands it to the callback; returns
  // how many were read.
  int handleReadable(int budget) {
    if (qos_.reliability == Reliability::kBestEffort) {
      // Newest win: keep only the last `depth` of what is waiting.
      std::deque<zmq::message_t> queue;
      for (int i = 0; i < budget; ++i) {
        zmq::message_t m;
        if (!sub_.recv(m, zmq::recv_flags::dontwait)) break;
        queue.push_back(std::move(m));
        if (queue.size() > std::max<uint32_t>(1, qos_.depth)) {
          queue.pop_front();
          ++dropped_;
        }
      }
      for (auto& m : queue) dispatch(m);
      return static_cast<int>(queue.size());
    }
    int read = 0;
    for (; read < budget; ++read) {
      zmq::message_t m;
      if (!sub_.recv(m, zmq::recv_flags::dontwait)) break;
      dispatch(m);
    }
    return read;
  }

  void counters(msgs::SubscriberStats& s) const {
    s.set_id(id_);
    s.set_received(received_);
    s.set_bytes(bytes_);
    s.set_gaps(gaps_);
    s.set_type_errors(typeErrors_);
    s.set_dropped(dropped_);
  }
  SubscriberCounters counters() const {
    return {received_.load(), bytes_.load(), gaps_.load(), typeErrors_.load(), dropped_.load()};
  }

 private:
  struct Peer {
    msgs::PublisherInfo info;
    std::string endpoint;
    int64_t downSinceMs = -1;
    int64_t lastArrivalMs = -1;  // of its last message here (steady ms)
    uint64_t finalSeq = 0;       // from the master when it went down (0: unknown)
    bool warned = false;
  };

  std::string typeMismatch(const std::string& type, uint64_t hash, const std::string& node) const {
    if (type != type_->name) {
      return str("topic ", topic_, " carries ", type, " (from node '", node,
                 "') but this subscriber expects ", type_->name,
                 ": those messages are refused. Subscribe with the right type or fix the "
                 "topic name/remap.");
    }
    return str("topic ", topic_, " carries ", type, " with another schema (hash ", hex(hash),
               " from node '", node, "', expected ", hex(type_->schemaHash),
               "): those messages are refused. Rebuild both nodes from the same msgs/.");
  }

  void disconnect(const std::string& ep) {
    try {
      sub_.disconnect(ep);
    } catch (const zmq::error_t&) {
    }
  }

  // Per-message objects, kept between messages so their strings keep their capacity. The
  // typed message is scratch_ (message == nullptr) but in a nested dispatch, which has its own.
  struct Decoded {
    msgs::Envelope env;
    RawMessage raw;
    std::unique_ptr<google::protobuf::Message> message;
  };

  void dispatch(const zmq::message_t& m) {
    if (dispatching_) {  // a callback spinning a nested loop: the reused objects are busy
      Decoded nested;
      if (scratch_) nested.message.reset(scratch_->New());
      dispatchWith(m, nested);
      return;
    }
    dispatching_ = true;
    struct Busy {
      bool& flag;
      ~Busy() { flag = false; }
    } busy{dispatching_};
    dispatchWith(m, decoded_);
  }

  void dispatchWith(const zmq::message_t& m, Decoded& d) {
    const auto* p = static_cast<const uint8_t*>(m.data());
    const size_t n = m.size();
    if (n < kFrameHeader || (p[0] != kFrameMagic && p[0] != kFrameEnd) || p[1] != kFrameVersion) {
      ++typeErrors_;
      return;
    }
    const size_t envSize = p[2] | (size_t{p[3]} << 8);
    msgs::Envelope& env = d.env;
    if (kFrameHeader + envSize > n || !env.ParseFromArray(p + kFrameHeader, static_cast<int>(envSize))) {
      ++typeErrors_;
      return;
    }
    auto peer = peers_.find(env.publisher_id());
    if (p[0] == kFrameEnd) {
      // The end of stream carries the publisher's last sequence number: what of it did not
      // arrive is a gap (only for a stream this subscriber was receiving).
      auto seen = lastSeq_.find(env.publisher_id());
      if (seen != lastSeq_.end() && seen->second != 0 && env.seq() > seen->second) {
        gaps_ += env.seq() - seen->second;
      }
      if (peer != peers_.end()) {
        disconnect(peer->second.endpoint);
        peers_.erase(peer);
      }
      lastSeq_.erase(env.publisher_id());
      return;
    }
    if (peer != peers_.end() && peer->second.downSinceMs >= 0) peer->second.lastArrivalMs = steadyNowMs();
    uint64_t& last = lastSeq_[env.publisher_id()];
    if (env.seq() <= last) return;  // a latched message seen before
    if (last != 0 && env.seq() > last + 1) gaps_ += env.seq() - last - 1;
    last = env.seq();
    // Lock-step: whatever happens to the message below, it is acknowledged once.
    struct StepScope {
      SubscriptionCore* self;
      const msgs::Envelope* env;
      bool active;
      ~StepScope() {
        if (!active) return;
        self->lockstep_->token = 0;
        self->lockstepDone_(*env, self->topic_, self->id_);
        self->lockstep_->produced.clear();
      }
    } scope{this, &env, env.lockstep_token() != 0 && lockstep_ != nullptr && lockstepDone_ != nullptr};
    if (scope.active) {
      lockstep_->token = env.lockstep_token();
      lockstep_->produced.clear();
    }

    RawMessage& raw = d.raw;
    raw.info.topic = topic_;
    raw.info.publisherId = env.publisher_id();
    raw.info.seq = env.seq();
    raw.info.publishTimeNs = env.publish_time_ns();
    raw.info.type = env.type();
    raw.info.publisher = peer != peers_.end() ? &peer->second.info : nullptr;
    raw.envelope = &env;
    raw.data = p + kFrameHeader + envSize;
    raw.size = n - kFrameHeader - envSize;

    google::protobuf::Message* message = d.message ? d.message.get() : scratch_;
    if (type_) {
      if (env.type() != type_->name || env.schema_hash() != type_->schemaHash) {
        ++typeErrors_;
        if (peer == peers_.end() || !peer->second.warned) {
          if (peer != peers_.end()) peer->second.warned = true;
          std::string from = peer != peers_.end() ? peer->second.info.node() : "?";
          log_(LogLevel::kError, typeMismatch(env.type(), env.schema_hash(), from));
        }
        return;
      }
      const bool parsed =
          borrow_.empty() ? message->ParseFromArray(raw.data, static_cast<int>(raw.size))
                          : parseBorrowing(raw.data, raw.size, borrow_, *message, raw.info.borrowed);
      if (!parsed) {
        ++typeErrors_;
        log_(LogLevel::kError, str("a message on ", topic_, " of type ", env.type(),
                                   " could not be parsed; it was dropped"));
        return;
      }
    }
    ++received_;
    bytes_ += raw.size;
    if (type_) {
      typed_(raw, message);
    } else {
      raw_(raw);
    }
  }

  LockstepContext* lockstep_;
  LockstepDone lockstepDone_;
  std::string topic_;
  const TypeInfo* type_;
  google::protobuf::Message* scratch_;
  Typed typed_;
  Raw raw_;
  QoS qos_;
  std::vector<int> borrow_;  // fields read in place (BorrowBytes)
  std::string node_;
  LogFn log_;
  uint64_t id_;
  zmq::socket_t sub_;
  Decoded decoded_;
  bool dispatching_ = false;
  std::map<uint64_t, Peer> peers_;
  std::map<uint64_t, uint64_t> lastSeq_;
  std::atomic<uint64_t> received_{0}, bytes_{0}, gaps_{0}, typeErrors_{0}, dropped_{0};
};

// ---- Node --------------------------------------------------------------------------------

class NodeImpl {
 public:
  struct Timer {
    int64_t periodNs;
    int64_t nextNs;
    std::function<void()> callback;
  };

  explicit NodeImpl(NodeOptions opts) : opts_(std::move(opts)), ctx_(1) {
    auto name = resolveName(opts_.ns, opts_.name);
    if (!name) throw std::runtime_error(str("invalid node name: ", name.status().message()));
    name_ = *name;
    opts_.masterAddress = masterAddress(opts_.masterAddress);
    if (opts_.host.empty()) {
      const char* h = std::getenv("MODELCAP_HOST");
      opts_.host = h && *h ? h : localAddressTowards(opts_.masterAddress);
    }
    if (opts_.handleSignals) installSignalHandlers();

    msgs::NodeInfo info;
    info.set_name(name_);
    info.set_host(hostName());
    info.set_host_id(hostId());
    info.set_pid(getpid());
    info.set_instance(randomId());
    info.set_heartbeat_timeout_ms(opts_.heartbeatTimeoutMs);
    instance_ = info.instance();

    MasterClient::Handlers h;
    h.onEvent = [this](const msgs::MasterReply& r) { onMasterEvent(r); };
    h.registrations = [this] { return registrations(); };
    h.fillHeartbeat = [this](msgs::Heartbeat& hb) { fillHeartbeat(hb); };
    h.log = [this](bool warn, const std::string& t) {
      log(warn ? LogLevel::kWarn : LogLevel::kInfo, t);
    };
    try {
      master_ = std::make_unique<MasterClient>(ctx_, opts_.masterAddress, info,
                                               opts_.heartbeatPeriodMs, std::move(h));
    } catch (const zmq::error_t& e) {
      throw std::runtime_error(str("invalid master address '", opts_.masterAddress, "': ",
                                   e.what(), " (use tcp://HOST:PORT or ipc://PATH)"));
    }
    msgs::MasterRequest reg;
    *reg.mutable_register_node()->mutable_node() = info;
    auto reply = master_->request(reg, opts_.masterTimeoutMs);
    if (!reply) {
      log(LogLevel::kWarn, str("no master at ", opts_.masterAddress,
                               " yet; running without it and registering when it appears "
                               "(start one with `modelcap master`)"));
    } else if (!reply->ok()) {
      log(LogLevel::kError, str("the master refused this node: ", reply->error()));
    }
    if (opts_.useSimTime) {
      simTimeSub_ = subscribeImpl("/clock", &typeInfoOf<msgs::Clock>(), new msgs::Clock,
                                  [this](const RawMessage&, google::protobuf::Message* m) {
                                    simTimeNs_ = static_cast<msgs::Clock*>(m)->stamp_ns();
                                  },
                                  nullptr, QoS::reliable(), {});
    }
    if (opts_.publishLog) {
      auto pub = advertiseImpl("/log", typeInfoOf<msgs::Log>(), QoS::bestEffort(100));
      if (pub) logPub_ = *pub;
    }
    // A node on sim time may be replayed in lock-step: its acknowledgements are ready.
    if (opts_.useSimTime) ensureAckPublisher();
  }

  void ensureAckPublisher() {
    if (ackPub_) return;
    auto pub = advertiseImpl("/lockstep/ack", typeInfoOf<msgs::LockstepAck>(), QoS::reliable());
    if (pub) ackPub_ = *pub;
    else log(LogLevel::kError, str("cannot advertise /lockstep/ack: ", pub.status().message()));
  }

  void sendLockstepAck(const msgs::Envelope& env, const std::string& topic, uint64_t subId) {
    ensureAckPublisher();
    if (!ackPub_) return;
    msgs::LockstepAck ack;
    ack.set_token(env.lockstep_token());
    ack.set_node(name_);
    ack.set_subscriber_id(subId);
    ack.mutable_handled()->set_publisher_id(env.publisher_id());
    ack.mutable_handled()->set_seq(env.seq());
    ack.mutable_handled()->set_topic(topic);
    for (auto& p : lockstep_.produced) *ack.add_produced() = std::move(p);
    Status s = ackPub_->publishWith(
        ack.ByteSizeLong(), [&](uint8_t* p) { ack.SerializeWithCachedSizesToArray(p); }, now());
    if (!s.isOk()) log(LogLevel::kError, str("lock-step acknowledgement failed: ", s.message()));
  }

  void setLockstepToken(uint64_t token) {
    if (token != 0) lockstep_.produced.clear();  // a new step; 0 keeps them for takeProduced
    lockstep_.token = token;
  }
  std::vector<msgs::MessageRef> takeProduced() {
    std::vector<msgs::MessageRef> out;
    out.swap(lockstep_.produced);
    return out;
  }

  ~NodeImpl() {
    std::vector<std::shared_ptr<PublisherCore>> pubs;
    {
      std::lock_guard<std::mutex> lock(registryMutex_);
      pubs = pubs_;
    }
    logPub_.reset();
    ackPub_.reset();
    for (auto& p : pubs) p->close();
    // Every stream ended at once; now each reliable one's subscribers take what is left.
    const int64_t deadline = steadyNowMs() + opts_.reliableLingerMs;
    for (auto& p : pubs) {
      if (!p->awaitTaken(deadline)) {
        log(LogLevel::kWarn, str("exiting with messages on ", p->topic(), " not yet taken by ",
                                 "a subscriber after ", opts_.reliableLingerMs,
                                 " ms; it counts them as gaps"));
      }
    }
    if (master_->connected()) {
      msgs::MasterRequest un;
      un.mutable_unregister_node()->set_name(name_);
      un.mutable_unregister_node()->set_instance(instance_);
      for (auto& p : pubs) p->counters(*un.mutable_unregister_node()->add_publishers());
      (void)master_->request(un, 300);
    }
    master_->stop();
    {
      std::lock_guard<std::mutex> lock(registryMutex_);
      subs_.clear();
      pubs_.clear();
    }
    pollSet_.reset();
    pubs.clear();
    // ctx_ closes last and lingers for the publishers' queued messages.
  }

  const std::string& name() const { return name_; }
  const NodeOptions& options() const { return opts_; }

  Result<std::string> resolveTopic(const std::string& topic) const {
    auto r = resolveName(opts_.ns, topic);
    if (!r) return invalidArgument(str("invalid topic name: ", r.status().message()));
    return opts_.remaps.apply(*r);
  }

  Result<std::shared_ptr<PublisherCore>> advertiseImpl(const std::string& topic,
                                                       const TypeInfo& type, QoS qos) {
    auto resolved = resolveTopic(topic);
    if (!resolved) return resolved.status();
    auto core = std::make_shared<PublisherCore>(
        ctx_, opts_, *resolved, type, qos, name_,
        [this](LogLevel l, const std::string& t) { log(l, t); }, &lockstep_,
        [this] { return now(); });
    MC_RETURN_IF_ERROR(core->bind(opts_.host));
    {
      std::lock_guard<std::mutex> lock(registryMutex_);
      pubs_.push_back(core);
      ++generation_;
    }
    msgs::MasterRequest req;
    req.mutable_advertise()->set_node(name_);
    *req.mutable_advertise()->mutable_publisher() = core->info();
    // Ask and wait when the master is there: the answer names the subscribers this
    // publisher must wait for before its first message.
    if (master_->answeredWithin(opts_.heartbeatTimeoutMs)) {
      auto reply = master_->request(req, opts_.masterTimeoutMs);
      if (reply && reply->ok()) {
        for (const auto& s : reply->matches().subscribers()) core->addExpected(s.id());
      } else if (!reply) {
        log(LogLevel::kWarn,
            str("the master did not confirm the publisher on ", *resolved, " within ",
                opts_.masterTimeoutMs, " ms (", reply.status().message(),
                "); subscribers it has not told this node of yet may miss its first messages"));
      } else {
        log(LogLevel::kWarn,
            str("the master refused the publisher on ", *resolved, ": ", reply->error()));
      }
    } else {
      master_->post(req);
    }
    return core;
  }

  Result<Subscription> subscribeImpl(const std::string& topic, const TypeInfo* type,
                                     google::protobuf::Message* scratch,
                                     SubscriptionCore::Typed typed, SubscriptionCore::Raw raw,
                                     QoS qos, std::vector<int> borrow) {
    auto resolved = resolveTopic(topic);
    Status borrowable = scratch && !borrow.empty()
                            ? checkBytesFields(scratch->GetDescriptor(), borrow)
                            : Status::ok();
    if (!resolved || !borrowable.isOk()) {
      delete scratch;
      if (!resolved) return resolved.status();
      return invalidArgument(str("cannot subscribe to ", *resolved, ": ", borrowable.message()));
    }
    auto core = std::make_shared<SubscriptionCore>(
        ctx_, opts_, *resolved, type, scratch, std::move(typed), std::move(raw), qos,
        std::move(borrow), name_,
        [this](LogLevel l, const std::string& t) { log(l, t); }, &lockstep_,
        LockstepContext::excluded(*resolved)
            ? SubscriptionCore::LockstepDone()
            : [this](const msgs::Envelope& env, const std::string& topic, uint64_t subId) {
                sendLockstepAck(env, topic, subId);
              });
    {
      std::lock_guard<std::mutex> lock(registryMutex_);
      subs_.push_back(core);
      ++generation_;
    }
    msgs::MasterRequest req;
    req.mutable_subscribe()->set_node(name_);
    *req.mutable_subscribe()->mutable_subscriber() = core->info();
    if (master_->answeredWithin(opts_.heartbeatTimeoutMs)) {
      auto reply = master_->request(req, opts_.masterTimeoutMs);
      if (reply && reply->ok()) {
        for (const auto& p : reply->matches().publishers()) core->connectTo(p);
      }
    } else {
      master_->post(req);
    }
    return Subscription(core);
  }

  void createTimer(std::chrono::nanoseconds period, std::function<void()> cb) {
    int64_t p = std::max<int64_t>(1, period.count());
    timers_.push_back({p, steadyNs() + p, std::move(cb)});
  }

  void spinOnce(int timeoutMs) {
    spinning_ = true;
    int64_t now = steadyNs();
    int64_t wait = timeoutMs;
    for (const auto& t : timers_) wait = std::min<int64_t>(wait, std::max<int64_t>(0, (t.nextNs - now) / 1000000));
    // The poll set is rebuilt only when publishers or subscriptions were added.
    if (pollGeneration_ != generation_.load() || !pollSet_) {
      std::lock_guard<std::mutex> lock(registryMutex_);
      pollGeneration_ = generation_.load();
      auto set = std::make_shared<PollSet>();
      set->subs = subs_;
      for (auto& pub : pubs_) {
        if (pub->polled()) set->pubs.push_back(pub);
      }
      set->items.push_back({nullptr, wake_.fd(), ZMQ_POLLIN, 0});
      for (auto& sub : set->subs) set->items.push_back({sub->handle(), 0, ZMQ_POLLIN, 0});
      for (auto& pub : set->pubs) set->items.push_back({pub->handle(), 0, ZMQ_POLLIN, 0});
      pollSet_ = std::move(set);
    }
    // A callback may spin a nested loop that rebuilds the poll set: this round keeps its
    // own reference to the set, and a nested round polls into its own items.
    std::shared_ptr<const PollSet> set = pollSet_;
    const auto& subs = set->subs;
    const auto& pubs = set->pubs;
    std::vector<zmq::pollitem_t> nestedItems;
    std::vector<zmq::pollitem_t>& items = spinDepth_ == 0 ? pollItems_ : nestedItems;
    std::vector<size_t> nestedReady;
    std::vector<size_t>& ready = spinDepth_ == 0 ? readyScratch_ : nestedReady;
    items.assign(set->items.begin(), set->items.end());
    ++spinDepth_;
    struct Depth {
      int& d;
      ~Depth() { --d; }
    } depth{spinDepth_};
    int rc = zmq_poll(items.data(), static_cast<int>(items.size()), static_cast<long>(wait));
    if (rc < 0) return;  // EINTR: the caller checks ok()
    if (items[0].revents & ZMQ_POLLIN) {
      wake_.drain();
      runCommands();
    }
    // Reliable subscriptions take turns, one message each, so that a backlog on one topic
    // does not hold the others back (the four views of a frame set are handled together,
    // not one view's queue first); a best-effort one reads all that waits and keeps the
    // newest.
    ready.clear();
    for (size_t i = 0; i < subs.size(); ++i) {
      if (!(items[1 + i].revents & ZMQ_POLLIN)) continue;
      if (subs[i]->reliable()) {
        ready.push_back(i);
      } else {
        subs[i]->handleReadable(256);
      }
    }
    for (int turn = 0; turn < 256 && !ready.empty(); ++turn) {
      size_t kept = 0;
      for (size_t k = 0; k < ready.size(); ++k)
        if (subs[ready[k]]->handleReadable(1) > 0) ready[kept++] = ready[k];
      ready.resize(kept);
    }
    for (size_t i = 0; i < pubs.size(); ++i) {
      if (items[1 + subs.size() + i].revents & ZMQ_POLLIN) pubs[i]->processSubscriptions();
    }
    now = steadyNs();
    for (auto& t : timers_) {
      if (now >= t.nextNs) {
        t.nextNs += t.periodNs;
        if (t.nextNs < now) t.nextNs = now + t.periodNs;  // fell behind: skip, don't burst
        t.callback();
      }
    }
    int64_t nowMs = steadyNowMs();
    if (nowMs - lastCleanupMs_ > 1000) {
      lastCleanupMs_ = nowMs;
      for (auto& s : subs) s->cleanup(nowMs);
    }
  }

  bool ok() const { return !shutdown_.load() && !g_signalled.load(); }
  void shutdown() {
    shutdown_ = true;
    wake_.notify();
  }

  int64_t now() const { return opts_.useSimTime ? simTimeNs_.load() : wallNowNs(); }

  void log(LogLevel level, const std::string& text) {
    if (level < opts_.logLevel) return;
    static const char* names[] = {"DEBUG", "INFO", "WARN", "ERROR"};
    if (!opts_.quiet || level >= LogLevel::kWarn) {
      std::fprintf(stderr, "[%s] [%s] %s\n", names[static_cast<int>(level)], name_.c_str(),
                   text.c_str());
    }
    static thread_local bool inLog = false;
    if (logPub_ && !inLog) {
      inLog = true;
      msgs::Log m;
      m.mutable_header()->set_stamp_ns(now());
      m.set_level(static_cast<msgs::Log::Level>(level));
      m.set_node(name_);
      m.set_text(text);
      (void)logPub_->publishWith(
          m.ByteSizeLong(), [&](uint8_t* p) { m.SerializeWithCachedSizesToArray(p); }, now());
      inLog = false;
    }
  }

  Result<msgs::GraphState> queryGraph(int timeoutMs) {
    msgs::MasterRequest q;
    q.mutable_graph_query();
    auto reply = master_->request(q, timeoutMs);
    if (!reply) return reply.status();
    return reply->graph();
  }
  bool masterConnected() const { return master_->connected(); }

 private:
  static int64_t steadyNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }

  void post(std::function<void()> f) {
    {
      std::lock_guard<std::mutex> lock(commandMutex_);
      commands_.push_back(std::move(f));
    }
    wake_.notify();
  }
  void runCommands() {
    std::vector<std::function<void()>> cmds;
    {
      std::lock_guard<std::mutex> lock(commandMutex_);
      cmds.swap(commands_);
    }
    for (auto& c : cmds) c();
  }

  // Agent thread.
  void onMasterEvent(const msgs::MasterReply& r) {
    std::lock_guard<std::mutex> lock(registryMutex_);
    auto forSubs = [&](const msgs::PublisherInfo& info, bool up) {
      for (auto& s : subs_) {
        if (s->topic() != info.topic()) continue;
        std::weak_ptr<SubscriptionCore> weak = s;
        post([weak, info, up] {
          if (auto sub = weak.lock()) {
            if (up) sub->connectTo(info);
            else sub->publisherDown(info.id(), info.final_seq());
          }
        });
      }
    };
    auto forPubs = [&](const msgs::SubscriberInfo& info, bool up) {
      for (auto& p : pubs_) {
        if (p->topic() != info.topic()) continue;
        if (up) p->addExpected(info.id());
        else p->removeExpected(info.id());
      }
    };
    switch (r.body_case()) {
      case msgs::MasterReply::kPublisherUp: forSubs(r.publisher_up(), true); break;
      case msgs::MasterReply::kPublisherDown: forSubs(r.publisher_down(), false); break;
      case msgs::MasterReply::kSubscriberUp: forPubs(r.subscriber_up(), true); break;
      case msgs::MasterReply::kSubscriberDown: forPubs(r.subscriber_down(), false); break;
      case msgs::MasterReply::kMatches:
        for (const auto& p : r.matches().publishers()) forSubs(p, true);
        for (const auto& s : r.matches().subscribers()) forPubs(s, true);
        break;
      default: break;
    }
  }

  std::vector<msgs::MasterRequest> registrations() {
    std::vector<msgs::MasterRequest> out;
    std::lock_guard<std::mutex> lock(registryMutex_);
    for (auto& p : pubs_) {
      msgs::MasterRequest r;
      r.mutable_advertise()->set_node(name_);
      *r.mutable_advertise()->mutable_publisher() = p->info();
      out.push_back(std::move(r));
    }
    for (auto& s : subs_) {
      msgs::MasterRequest r;
      r.mutable_subscribe()->set_node(name_);
      *r.mutable_subscribe()->mutable_subscriber() = s->info();
      out.push_back(std::move(r));
    }
    return out;
  }

  void fillHeartbeat(msgs::Heartbeat& hb) {
    hb.set_spinning(spinning_.load());
    std::lock_guard<std::mutex> lock(registryMutex_);
    for (auto& p : pubs_) {
      if (!p->polled()) p->readSubscriptionsIfIdle();
      p->counters(*hb.add_publishers());
    }
    for (auto& s : subs_) s->counters(*hb.add_subscribers());
  }

  NodeOptions opts_;
  std::string name_;
  uint64_t instance_ = 0;
  zmq::context_t ctx_;
  std::unique_ptr<MasterClient> master_;
  Wakeup wake_;
  std::mutex commandMutex_;
  std::vector<std::function<void()>> commands_;
  std::mutex registryMutex_;
  std::vector<std::shared_ptr<PublisherCore>> pubs_;
  std::vector<std::shared_ptr<SubscriptionCore>> subs_;
  std::vector<Timer> timers_;
  std::atomic<bool> shutdown_{false};
  std::atomic<int64_t> simTimeNs_{0};
  std::shared_ptr<PublisherCore> logPub_;
  std::shared_ptr<PublisherCore> ackPub_;
  LockstepContext lockstep_;
  std::atomic<bool> spinning_{false};
  std::atomic<uint64_t> generation_{1};
  struct PollSet {
    std::vector<std::shared_ptr<SubscriptionCore>> subs;
    std::vector<std::shared_ptr<PublisherCore>> pubs;
    std::vector<zmq::pollitem_t> items;  // wake fd, subscriptions, publishers
  };
  uint64_t pollGeneration_ = 0;
  std::shared_ptr<const PollSet> pollSet_;
  std::vector<zmq::pollitem_t> pollItems_;  // the outermost round's poll results
  int spinDepth_ = 0;
  Result<Subscription> simTimeSub_ = Subscription();
  std::vector<size_t> readyScratch_;  // the outermost round's readable reliable subscriptions
  int64_t lastCleanupMs_ = 0;
};

}  // namespace internal

// ---- Public wrappers ---------------------------------------------------------------------

Status RawPublisher::publishSerialized(const std::string& bytes) {
  MC_CHECK(core_ != nullptr, "publish on an empty publisher");
  return core_->publishWith(
      bytes.size(), [&](uint8_t* p) { std::memcpy(p, bytes.data(), bytes.size()); },
      core_->now());
}

Status RawPublisher::publish(const google::protobuf::Message& message) {
  return publish(message, {});
}

Status RawPublisher::publish(const google::protobuf::Message& message,
                             std::initializer_list<BytesField> fields) {
  MC_CHECK(core_ != nullptr, "publish on an empty publisher");
  const google::protobuf::Descriptor* type = message.GetDescriptor();
  if (type->full_name() != core_->type().name) {
    return invalidArgument(str("cannot publish a ", type->full_name(), " on ", core_->topic(),
                               ", which carries ", core_->type().name));
  }
  if (fields.size() > 0) {
    if (Status s = checkFieldsBeside(message, fields); !s.isOk()) {
      return invalidArgument(str("cannot publish on ", core_->topic(), ": ", s.message()));
    }
  }
  const size_t n = serializedSizeWith(message, fields);
  return core_->publishWith(n, [&](uint8_t* p) { serializeWith(message, fields, p); }, core_->now());
}

const std::string& RawPublisher::topic() const { return core_->topic(); }
const std::string& RawPublisher::typeName() const { return core_->type().name; }
PublisherCounters RawPublisher::counters() const { return core_->counters(); }
size_t RawPublisher::connectedSubscribers() const { return core_->connected(); }
uint64_t RawPublisher::id() const { return core_->id(); }
uint64_t RawPublisher::lastSeq() const { return core_->lastSeq(); }

const std::string& Subscription::topic() const { return core_->topic(); }
SubscriberCounters Subscription::counters() const { return core_->counters(); }
size_t Subscription::connectedPublishers() const { return core_->connectedPublishers(); }
bool Subscription::receivedFrom(uint64_t publisherId) const {
  return core_->receivedFrom(publisherId);
}

Node::Node(NodeOptions options) : impl_(std::make_unique<internal::NodeImpl>(std::move(options))) {}
Node::~Node() = default;

const std::string& Node::name() const { return impl_->name(); }
const NodeOptions& Node::options() const { return impl_->options(); }
Result<std::string> Node::resolveTopic(const std::string& t) const { return impl_->resolveTopic(t); }

Result<std::shared_ptr<internal::PublisherCore>> Node::advertiseType(const std::string& topic,
                                                                     const TypeInfo& type, QoS qos) {
  return impl_->advertiseImpl(topic, type, qos);
}

Result<RawPublisher> Node::advertiseRaw(const std::string& topic, const TypeInfo& type, QoS qos) {
  auto core = impl_->advertiseImpl(topic, type, qos);
  if (!core) return core.status();
  return RawPublisher(std::move(*core));
}

Result<Subscription> Node::subscribeType(const std::string& topic, const TypeInfo* type,
                                         google::protobuf::Message* scratch, TypedCallback typed,
                                         std::function<void(const RawMessage&)> raw, QoS qos,
                                         BorrowBytes borrow) {
  return impl_->subscribeImpl(topic, type, scratch, std::move(typed), std::move(raw), qos,
                              std::move(borrow.fields));
}

Result<Subscription> Node::subscribeRaw(const std::string& topic,
                                        std::function<void(const RawMessage&)> callback, QoS qos) {
  return impl_->subscribeImpl(topic, nullptr, nullptr, nullptr, std::move(callback), qos, {});
}

void Node::createTimer(std::chrono::nanoseconds period, std::function<void()> callback) {
  impl_->createTimer(period, std::move(callback));
}

int Node::spin() {
  while (impl_->ok()) impl_->spinOnce(100);
  return 0;
}
void Node::spinOnce(int timeoutMs) { impl_->spinOnce(timeoutMs); }
bool Node::spinUntil(const std::function<bool()>& done, int timeoutMs) {
  const int64_t deadline = internal::steadyNowMs() + timeoutMs;
  while (!done()) {
    int64_t left = deadline - internal::steadyNowMs();
    if (left <= 0 || !impl_->ok()) return done();
    impl_->spinOnce(static_cast<int>(std::min<int64_t>(left, 50)));
  }
  return true;
}
void Node::shutdown() { impl_->shutdown(); }
bool Node::ok() const { return impl_->ok(); }
int64_t Node::now() const { return impl_->now(); }
void Node::log(LogLevel level, const std::string& text) { impl_->log(level, text); }
Result<msgs::GraphState> Node::queryGraph(int timeoutMs) { return impl_->queryGraph(timeoutMs); }
bool Node::masterConnected() const { return impl_->masterConnected(); }
bool Node::signalled() { return internal::g_signalled.load(); }
void Node::setLockstepToken(uint64_t token) { impl_->setLockstepToken(token); }
std::vector<msgs::MessageRef> Node::takeLockstepProduced() { return impl_->takeProduced(); }

}  // namespace modelcap
