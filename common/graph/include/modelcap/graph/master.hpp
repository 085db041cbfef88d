// `modelcap master`: the registry process. Holds who publishes and subscribes what and
// where; data never flows through it.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>

#include "modelcap/core/status.hpp"

namespace modelcap {

inline constexpr const char* kDefaultMasterAddress = "tcp://127.0.0.1:11411";
// Requests larger than this are refused by the transport (the peer is disconnected).
inline constexpr int64_t kMasterMaxRequestBytes = 4 << 20;

// The master address: `flag` when given, else $MODELCAP_MASTER, else the default.
std::string masterAddress(const std::string& flag = "");

struct MasterOptions {
  std::string address = kDefaultMasterAddress;  // ZeroMQ endpoint to bind; port may be '*'
  int expireCheckMs = 50;                         // how often liveness is checked
  bool verbose = false;                           // log every registration change
};

// Runs until `stop` becomes true. `onBound` receives the bound endpoint (with the real
// port when '*' was asked for).
Status runMaster(const MasterOptions& options, const std::atomic<bool>& stop,
                 const std::function<void(const std::string&)>& onBound);

}  // namespace modelcap

#include "graph.pb.h"

namespace modelcap {

// A master running on a background thread of this process, on an ephemeral port unless
// told otherwise: tests, benchmarks and `modelcap bag replay` use it. Stops when destroyed.
class MasterThread {
 public:
  explicit MasterThread(const std::string& address = "tcp://127.0.0.1:*");
  ~MasterThread();
  MasterThread(const MasterThread&) = delete;
  MasterThread& operator=(const MasterThread&) = delete;
  // The bound endpoint; empty when the master could not start (see status()).
  const std::string& address() const { return address_; }
  const Status& status() const { return status_; }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::string address_;
  Status status_;
};

// Asks the master at `address` for the graph without registering a node (CLI queries).
Result<msgs::GraphState> queryMaster(const std::string& address, int timeoutMs = 2000);

}  // namespace modelcap
