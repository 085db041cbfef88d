// The master's bookkeeping, without sockets: who publishes and subscribes what, who is
// alive, and which events each node must be told. `Master` wraps it in a ROUTER socket.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "graph.pb.h"

namespace modelcap {

// Bounds on what the master stores (and sends with every graph query).
inline constexpr size_t kMaxGraphNameBytes = 256;           // node, topic and type names
inline constexpr size_t kMaxEndpointBytes = 256;            // endpoints and host names
inline constexpr size_t kMaxDescriptorSetBytes = 1u << 20;  // a type's FileDescriptorSet
inline constexpr uint32_t kMinHeartbeatTimeoutMs = 100;     // a node's own heartbeat timeout
inline constexpr uint32_t kMaxHeartbeatTimeoutMs = 60000;

struct Outgoing {
  std::string peer;  // ZeroMQ routing id of the node
  msgs::MasterReply reply;
};

class Registry {
 public:
  explicit Registry(uint64_t instance) : instance_(instance) {}

  // Handles one request from `peer`; returns the reply (first) and the events it causes.
  std::vector<Outgoing> handle(const std::string& peer, const msgs::MasterRequest& request,
                               int64_t nowMs);
  // Forgets nodes whose heartbeat is older than their timeout; returns the events.
  std::vector<Outgoing> expire(int64_t nowMs);

  msgs::GraphState state() const;
  uint64_t instance() const { return instance_; }
  size_t nodeCount() const { return nodes_.size(); }

 private:
  struct NodeEntry {
    msgs::NodeInfo info;
    std::string peer;
    int64_t lastSeenMs = 0;
  };

  msgs::MasterReply makeReply(const msgs::MasterRequest& request) const;
  msgs::MasterReply makeEvent() const;  // an unsolicited event from this master
  void removeNode(const std::string& name, std::vector<Outgoing>& out);
  void removePublisher(uint64_t id, std::vector<Outgoing>& out);
  void removeSubscriber(uint64_t id, std::vector<Outgoing>& out);
  const NodeEntry* nodeOf(const std::string& name) const;

  uint64_t instance_;
  std::map<std::string, NodeEntry> nodes_;
  std::map<uint64_t, msgs::PublisherInfo> publishers_;
  std::map<uint64_t, msgs::SubscriberInfo> subscribers_;
  std::map<uint64_t, msgs::PublisherStats> publisherStats_;
  std::map<uint64_t, msgs::SubscriberStats> subscriberStats_;
};

}  // namespace modelcap
