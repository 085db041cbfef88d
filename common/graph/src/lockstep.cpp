#include "modelcap/graph/lockstep.hpp"

#include <chrono>

#include "internal.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

LockstepCoordinator::LockstepCoordinator(Node& node) : node_(node) {
  auto sub = node_.subscribe<msgs::LockstepAck>(
      "/lockstep/ack",
      [this](const msgs::LockstepAck& ack, const MessageInfo&) { inbox_.push_back(ack); });
  MC_CHECK(sub.isOk(), "cannot subscribe to /lockstep/ack: " + sub.status().message());
  ackSub_ = *sub;
}

Status LockstepCoordinator::refreshSubscriberCounts() {
  auto g = node_.queryGraph();
  if (!g) return g.status();
  subscribers_.clear();
  for (const auto& t : g->topics()) subscribers_[t.name()] = static_cast<size_t>(t.subscribers_size());
  return Status::ok();
}

size_t LockstepCoordinator::subscriptionsOf(const std::string& topic) {
  auto it = subscribers_.find(topic);
  if (it != subscribers_.end()) return it->second;
  if (!refreshSubscriberCounts().isOk()) return 0;
  return subscribers_[topic];
}

Status LockstepCoordinator::waitForGraph(const std::vector<std::string>& topics,
                                         const std::vector<std::string>& nodes, int timeoutMs) {
  const int64_t deadline = internal::steadyNowMs() + timeoutMs;
  std::string why;
  while (true) {
    auto g = node_.queryGraph();
    if (!g) return g.status();
    why.clear();
    for (const auto& want : nodes) {
      bool found = false;
      for (const auto& n : g->nodes()) found |= n.name() == want;
      if (!found) why = str("node ", want, " has not registered yet");
    }
    for (const auto& n : g->nodes()) {
      if (n.name() != node_.name() && !n.spinning()) why = str("node ", n.name(), " is not spinning yet");
    }
    for (const auto& topic : topics) {
      bool found = false;
      for (const auto& t : g->topics()) found |= t.name() == topic && t.subscribers_size() > 0;
      if (!found) why = str("topic ", topic, " has no subscriber yet");
    }
    for (const auto& t : g->topics()) {
      std::map<uint64_t, uint32_t> connected;
      for (const auto& s : t.publisher_stats()) connected[s.id()] = s.connected();
      for (const auto& p : t.publishers()) {
        auto it = connected.find(p.id());
        uint32_t c = it == connected.end() ? 0 : it->second;
        if (c < static_cast<uint32_t>(t.subscribers_size()))
          why = str("publisher of ", t.name(), " on ", p.node(), " has ", c, " of ",
                    t.subscribers_size(), " subscribers connected");
      }
    }
    if (why.empty()) return refreshSubscriberCounts();
    if (internal::steadyNowMs() >= deadline) {
      return timeoutError(str("the graph was not ready for lock-step replay within ", timeoutMs,
                              " ms: ", why));
    }
    node_.spinOnce(50);
  }
}

Status LockstepCoordinator::publishUnder(uint64_t token, const std::function<Status()>& publish,
                                         std::vector<msgs::MessageRef>* roots) {
  node_.setLockstepToken(token);
  Status s = publish();
  node_.setLockstepToken(0);
  for (auto& r : node_.takeLockstepProduced()) roots->push_back(std::move(r));
  return s;
}

Status LockstepCoordinator::tagged(const std::function<Status()>& publish, int timeoutMs) {
  const uint64_t token = nextToken_++;
  std::vector<msgs::MessageRef> roots;
  MC_RETURN_IF_ERROR(publishUnder(token, publish, &roots));
  return waitDone(token, roots, timeoutMs);
}

Status LockstepCoordinator::step(RawPublisher& publisher, const google::protobuf::Message& message,
                                 int timeoutMs) {
  return tagged([&] { return publisher.publish(message); }, timeoutMs);
}

Status LockstepCoordinator::stepSerialized(RawPublisher& publisher, const std::string& bytes,
                                           int timeoutMs) {
  return tagged([&] { return publisher.publishSerialized(bytes); }, timeoutMs);
}

void LockstepCoordinator::beginGroup() {
  groupToken_ = nextToken_++;
  groupRoots_.clear();
}

Status LockstepCoordinator::addToGroup(RawPublisher& publisher, const std::string& bytes) {
  if (!groupToken_) return failedPrecondition("lock-step: addToGroup without beginGroup");
  return publishUnder(groupToken_, [&] { return publisher.publishSerialized(bytes); },
                      &groupRoots_);
}

Status LockstepCoordinator::endGroup(int timeoutMs) {
  if (!groupToken_) return Status::ok();
  const uint64_t token = groupToken_;
  groupToken_ = 0;
  std::vector<msgs::MessageRef> roots = std::move(groupRoots_);
  groupRoots_.clear();
  return waitDone(token, roots, timeoutMs);
}

Status LockstepCoordinator::waitDone(uint64_t token, const std::vector<msgs::MessageRef>& roots,
                                     int timeoutMs) {
  ++stats_.steps;
  std::map<Key, size_t> expected;  // known messages -> subscriptions that must acknowledge
  std::map<Key, size_t> acked;     // acknowledgements received per message
  for (const auto& r : roots) {
    expected[{r.publisher_id(), r.seq()}] = subscriptionsOf(r.topic());
    ++stats_.messages;
  }
  auto done = [&] {
    for (const auto& [k, n] : acked)
      if (!expected.count(k)) return false;  // names a message whose producer is unheard
    for (const auto& [k, n] : expected) {
      auto it = acked.find(k);
      if ((it == acked.end() ? 0 : it->second) < n) return false;
    }
    return true;
  };
  const int64_t deadline = internal::steadyNowMs() + timeoutMs;
  while (true) {
    for (const auto& ack : inbox_) {
      if (ack.token() != token) continue;  // a late answer to an earlier step cannot be
      ++stats_.acks;
      ++acked[{ack.handled().publisher_id(), ack.handled().seq()}];
      for (const auto& p : ack.produced()) {
        expected[{p.publisher_id(), p.seq()}] = subscriptionsOf(p.topic());
        ++stats_.messages;
      }
    }
    inbox_.clear();
    if (done()) return Status::ok();
    if (internal::steadyNowMs() >= deadline) {
      size_t missing = 0;
      for (const auto& [k, n] : expected) {
        auto it = acked.find(k);
        missing += n - std::min(n, it == acked.end() ? 0 : it->second);
      }
      return timeoutError(str("lock-step token ", token, ": ", missing,
                              " acknowledgement(s) outstanding after ", timeoutMs,
                              " ms (a best-effort subscriber, or a node that publishes from a "
                              "timer or another thread?)"));
    }
    node_.spinOnce(20);
  }
}

}  // namespace modelcap
