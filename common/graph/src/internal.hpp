// Private pieces of the graph library shared between its sources.
#pragma once

#include <zmq.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "graph.pb.h"
#include "modelcap/core/status.hpp"

namespace modelcap::internal {

int64_t steadyNowMs();
int64_t wallNowNs();
uint64_t randomId();
// hostname:boot-id:uid — two endpoints with the same host id can use IPC.
const std::string& hostId();
std::string hostName();
// A private folder for IPC endpoints, /tmp/modelcap-<uid> (or $MODELCAP_IPC_DIR).
std::string ipcDir();

// A self-pipe: another thread calls notify(); a poller waits on fd().
class Wakeup {
 public:
  Wakeup();
  ~Wakeup();
  void notify();
  void drain();
  int fd() const { return fds_[0]; }

 private:
  int fds_[2] = {-1, -1};
};

// The node's link to the master: a DEALER on its own thread that sends requests (resent
// until answered or timed out), heartbeats, and re-registers after a master restart.
class MasterClient {
 public:
  struct Handlers {
    // Unsolicited events (publisher/subscriber up/down) and replies to re-registration.
    std::function<void(const msgs::MasterReply&)> onEvent;
    // The requests that re-create this node's registrations on a new master.
    std::function<std::vector<msgs::MasterRequest>()> registrations;
    // Fills a heartbeat with the node's counters.
    std::function<void(msgs::Heartbeat&)> fillHeartbeat;
    // Logs a line about the master connection.
    std::function<void(bool warn, const std::string&)> log;
  };

  // `node` empty: a client that only asks questions (the CLI), no registration.
  MasterClient(zmq::context_t& ctx, std::string address, msgs::NodeInfo node, int heartbeatMs,
               Handlers handlers);
  ~MasterClient();

  // Sends a request and waits for its reply; times out with a Status.
  Result<msgs::MasterReply> request(msgs::MasterRequest request, int timeoutMs);
  // Sends a request and does not wait (used at shutdown).
  void post(msgs::MasterRequest request);
  bool connected() const { return connected_.load(); }
  // Connected, or the master answered less than `ms` ago: a master that a loaded machine
  // kept silent for a few heartbeats is likely still there, and worth a request.
  bool answeredWithin(int ms) const {
    const int64_t last = lastReplyMs_.load();
    return connected_.load() || (last >= 0 && steadyNowMs() - last < ms);
  }
  const std::string& address() const { return address_; }
  void stop();

 private:
  struct Pending {
    msgs::MasterRequest request;
    int64_t deadlineMs = 0;
    int64_t lastSentMs = -1;
    std::shared_ptr<std::promise<Result<msgs::MasterReply>>> promise;  // null: internal
  };
  void run();
  bool trySend(const msgs::MasterRequest& request);
  void reregister(int64_t now);

  zmq::context_t& ctx_;
  std::string address_;
  msgs::NodeInfo node_;
  int heartbeatMs_;
  Handlers handlers_;
  Wakeup wake_;
  std::mutex mutex_;
  std::deque<Pending> queue_;  // from callers, not yet taken by the thread
  std::atomic<bool> stop_{false};
  std::atomic<bool> connected_{false};
  std::atomic<uint64_t> nextId_{1};
  std::thread thread_;
  // Thread-only state.
  std::unique_ptr<zmq::socket_t> dealer_;
  std::map<uint64_t, Pending> pending_;
  std::atomic<int64_t> lastReplyMs_{-1};  // written by the thread, read by answeredWithin()
  int64_t lastReregisterMs_ = -1000000;
  uint64_t masterInstance_ = 0;
  bool everConnected_ = false;
};

// Wire format of one data message: 'M', version 1, u16 little-endian envelope length,
// the Envelope, then the payload — one ZeroMQ frame, so it is queued and dropped whole.
inline constexpr uint8_t kFrameMagic = 'M';
inline constexpr uint8_t kFrameEnd = 'E';  // end of stream: the publisher is closing
inline constexpr uint8_t kFrameVersion = 1;
inline constexpr size_t kFrameHeader = 4;
// A subscriber's presence token: subscribing to this prefix tells the publisher "I am
// connected and subscribed". Data frames start with 'M' or 'E' and never match it.
inline constexpr char kTokenPrefix = '\xff';
std::string subscriberToken(uint64_t subscriberId);

// Lock-step bookkeeping of one node (loop thread only): the token of the message being
// handled and the messages published while handling it.
struct LockstepContext {
  uint64_t token = 0;
  std::vector<msgs::MessageRef> produced;
  // Graph-internal topics are neither tagged nor counted.
  static bool excluded(const std::string& topic) {
    return topic == "/log" || topic.rfind("/lockstep/", 0) == 0;
  }
};

}  // namespace modelcap::internal
