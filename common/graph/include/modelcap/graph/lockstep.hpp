// The player's side of lock-step replay: hand out the next message only when the graph has
// finished with the previous one.
//
// Protocol (exact by construction, no timeouts guessed): the player tags a message with a
// token. Every subscription that handles a tagged message acknowledges it on
// /lockstep/ack, naming the message and every message its callback published meanwhile
// (those carry the token too). The player knows each message's topic and how many
// subscriptions that topic has (from the master). The graph is done with the token when
// every message known so far has been acknowledged by every subscription of its topic and
// no acknowledgement names an unknown message: any message not yet known was published by
// a handler whose acknowledgement is still to come, so an incomplete tree always shows.
//
// Requirements on the graph: reliable subscriptions, and nodes that publish from their
// callbacks (not from timers). Nodes started with use_sim_time advertise /lockstep/ack
// at start; others do on their first tagged message.
#pragma once

#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "modelcap/graph/node.hpp"

namespace modelcap {

struct LockstepStats {
  uint64_t steps = 0;
  uint64_t acks = 0;
  uint64_t messages = 0;  // messages in all causal trees, played ones included
};

class LockstepCoordinator {
 public:
  explicit LockstepCoordinator(Node& node);

  // Waits until the graph is wired: every node in `nodes` is registered, every other node
  // spins, every topic in `topics` has at least one subscriber, and every publisher has all
  // its topic's subscribers connected.
  Status waitForGraph(const std::vector<std::string>& topics, const std::vector<std::string>& nodes,
                      int timeoutMs);

  // Publishes one message tagged with a fresh token and waits until the graph is done with
  // it (or `timeoutMs` passes: an error naming what is outstanding).
  Status step(RawPublisher& publisher, const google::protobuf::Message& message, int timeoutMs);
  Status stepSerialized(RawPublisher& publisher, const std::string& bytes, int timeoutMs);

  // A step of several messages the graph works on at once: each published under the same
  // token, then endGroup waits until the graph is done with all of them. The graph's output
  // is then fixed only if no node's output depends on the order in which it receives the
  // messages of one group (true of frame-set pipelines that wait for a whole set).
  void beginGroup();
  Status addToGroup(RawPublisher& publisher, const std::string& bytes);
  Status endGroup(int timeoutMs);
  bool groupOpen() const { return groupToken_ != 0; }

  const LockstepStats& stats() const { return stats_; }

 private:
  struct Key {
    uint64_t publisher;
    uint64_t seq;
    bool operator<(const Key& o) const {
      return publisher != o.publisher ? publisher < o.publisher : seq < o.seq;
    }
  };
  // Publishes under a fresh token and waits for the graph.
  Status tagged(const std::function<Status()>& publish, int timeoutMs);
  // Publishes with `token`, appending what was published to `roots`.
  Status publishUnder(uint64_t token, const std::function<Status()>& publish,
                      std::vector<msgs::MessageRef>* roots);
  Status refreshSubscriberCounts();
  Status waitDone(uint64_t token, const std::vector<msgs::MessageRef>& roots, int timeoutMs);
  size_t subscriptionsOf(const std::string& topic);

  Node& node_;
  Subscription ackSub_;
  std::vector<msgs::LockstepAck> inbox_;
  std::map<std::string, size_t> subscribers_;  // topic -> subscriptions
  uint64_t nextToken_ = 1;
  uint64_t groupToken_ = 0;                     // the open group's token, 0 when none
  std::vector<msgs::MessageRef> groupRoots_;    // its messages
  LockstepStats stats_;
};

}  // namespace modelcap
