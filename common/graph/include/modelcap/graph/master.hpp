// `modelcap master`: the registry process. Holds who publishes and subscribes what and
// where; data never flows through it.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "modelcap/core/status.hpp"

namespace modelcap {

inline constexpr const char* kDefaultMasterAddress = "tcp://127.0.0.1:11411";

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

// Asks the master at `address` for the graph without registering a node (CLI queries).
Result<msgs::GraphState> queryMaster(const std::string& address, int timeoutMs = 2000);

}  // namespace modelcap
