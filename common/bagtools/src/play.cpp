#include <chrono>

#include "graph.pb.h"
#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/type_support.hpp"

namespace modelcap::bagtools {

namespace {
int64_t steadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

void RatePacing::begin(uint64_t firstLogTimeNs) {
  first_ = firstLogTimeNs;
  startSteadyNs_ = steadyNs();
}

bool RatePacing::wait(uint64_t logTimeNs, Node& node) {
  if (!node.ok() || Node::signalled()) return false;
  if (rate_ <= 0) {
    node.spinOnce(0);
    return node.ok();
  }
  const double offset = static_cast<double>(logTimeNs > first_ ? logTimeNs - first_ : 0) / rate_;
  const int64_t due = startSteadyNs_ + static_cast<int64_t>(offset);
  for (;;) {
    if (!node.ok() || Node::signalled()) return false;
    const int64_t left = due - steadyNs();
    if (left <= 0) return true;
    // The loop keeps serving the node (connections, heartbeats) while it waits.
    node.spinOnce(static_cast<int>(std::min<int64_t>(left / 1000000, 50)));
  }
}

Result<std::pair<std::string, std::string>> parseRemap(const std::string& text) {
  auto pos = text.find(":=");
  if (pos == std::string::npos || pos == 0 || pos + 2 >= text.size())
    return invalidArgument(str("remap '", text, "' is not FROM:=TO (e.g. /chatter:=/chatter2)"));
  return std::make_pair(text.substr(0, pos), text.substr(pos + 2));
}

Result<PlayResult> playBag(Node& node, const PlayOptions& o, PacingStrategy& pacing) {
  auto opened = bag::McapReader::open(o.path);
  if (!opened) {
    return Status(opened.status().code(),
                  str(o.path, ": ", opened.status().message(),
                      "; 'modelcap bag recover' may rebuild a playable file"));
  }
  const bag::McapReader& reader = **opened;
  std::set<std::string> have;
  for (const auto& [id, ch] : reader.channels()) have.insert(ch.topic);
  for (const auto& t : o.topics)
    if (!have.count(t))
      return notFound(str("the bag has no topic '", t, "' (topics: ",
                          join({have.begin(), have.end()}, ", "), "); see 'modelcap bag info'"));

  // One publisher per (published topic, type), shared by channels that map to it.
  DynamicTypes types;
  std::map<std::pair<std::string, std::string>, RawPublisher> byTopicType;
  std::map<uint16_t, RawPublisher*> byChannel;
  PlayResult result;
  for (const auto& [id, ch] : reader.channels()) {
    if (!o.topics.empty() && !o.topics.count(ch.topic)) continue;
    auto sit = reader.schemas().find(ch.schemaId);
    if (sit == reader.schemas().end() || sit->second.encoding != "protobuf") {
      result.warnings.push_back(str(ch.topic, ": no protobuf schema; not played"));
      continue;
    }
    const bag::Schema& schema = sit->second;
    Status added = types.addDescriptorSet(schema.data);
    if (!added.isOk())
      return Status(added.code(), str("schema of ", ch.topic, ": ", added.message()));
    auto proto = types.prototype(schema.name);
    if (!proto) return Status(proto.status().code(), str("schema of ", ch.topic, ": ", proto.status().message()));
    std::string out = ch.topic;
    if (auto r = o.remaps.find(ch.topic); r != o.remaps.end()) out = r->second;
    auto key = std::make_pair(out, schema.name);
    auto it = byTopicType.find(key);
    if (it == byTopicType.end()) {
      auto pub = node.advertiseRaw(out, typeInfo((*proto)->GetDescriptor()), QoS::reliable());
      if (!pub) return Status(pub.status().code(), str("advertising ", out, ": ", pub.status().message()));
      it = byTopicType.emplace(key, *pub).first;
    }
    byChannel[id] = &it->second;
  }
  if (byChannel.empty()) return notFound("nothing to play: no selected topic has a protobuf schema");

  Publisher<msgs::Clock> clockPub;
  if (o.clock) {
    auto c = node.advertise<msgs::Clock>("/clock");
    if (!c) return Status(c.status().code(), str("advertising /clock: ", c.status().message()));
    clockPub = *c;
  }

  // Bounded wait so the first messages are not published before anyone listens.
  auto allConnected = [&] {
    for (auto& [k, p] : byTopicType)
      if (p.connectedSubscribers() == 0) return false;
    return true;
  };
  if (o.waitSubscribersMs > 0) node.spinUntil(allConnected, o.waitSubscribersMs);
  for (auto& [k, p] : byTopicType)
    if (p.connectedSubscribers() == 0) result.warnings.push_back(str(k.first, ": no subscriber"));

  {
    std::vector<std::string> topics;
    for (auto& [k, p] : byTopicType) topics.push_back(k.first);
    Status prepared = pacing.prepare(node, topics);
    if (!prepared.isOk()) return prepared;
  }
  bool clockSent = false;
  uint64_t lastClock = 0;

  const bag::BagInfo info = reader.info();
  bag::ReadFilter filter;
  filter.topics = o.topics;
  filter.startNs = info.startNs + static_cast<uint64_t>(std::max(0.0, o.startS) * 1e9);
  if (o.durationS > 0) filter.endNs = filter.startNs + static_cast<uint64_t>(o.durationS * 1e9);
  PlayProgress progress;
  progress.startNs = filter.startNs;
  progress.endNs = std::min<uint64_t>(filter.endNs, info.endNs);

  for (int pass = 0;; ++pass) {
    progress.pass = pass;
    auto cursor = reader.messages(filter);
    if (!cursor) return cursor.status();
    bag::MessageView v;
    bool first = true, stopped = false;
    for (;;) {
      auto r = (*cursor)->next(v);
      if (!r) return Status(r.status().code(), str(o.path, ": ", r.status().message()));
      if (!*r) break;
      auto pit = byChannel.find(v.message.channelId);
      if (pit == byChannel.end()) continue;
      if (first) {
        pacing.begin(v.message.logTime);
        first = false;
      }
      if (!pacing.wait(v.message.logTime, node)) {
        stopped = true;
        break;
      }
      if (clockPub && (pacing.clockEveryMessage() || !clockSent || v.message.logTime != lastClock)) {
        msgs::Clock c;
        c.set_stamp_ns(static_cast<int64_t>(v.message.logTime));
        Status cs = pacing.sendClock(clockPub, c, node);
        if (!cs.isOk()) return Status(cs.code(), str("/clock: ", cs.message()));
        clockSent = true;
        lastClock = v.message.logTime;
      }
      Status s = pacing.send(*pit->second, v.message.data, node);
      if (!s.isOk()) return Status(s.code(), str(pit->second->topic(), ": ", s.message()));
      pacing.published(v.message.logTime, node);
      ++result.published;
      ++result.perTopic[pit->second->topic()];
      progress.published = result.published;
      progress.logTimeNs = v.message.logTime;
      if (o.progress) o.progress(progress);
    }
    Status finished = pacing.finish(node);
    if (!finished.isOk()) return finished;
    if (stopped || !o.loop || first) break;
  }
  return result;
}

}  // namespace modelcap::bagtools

namespace modelcap::bagtools {

Status LockstepPacing::prepare(Node& node, const std::vector<std::string>& topics) {
  (void)node;
  return coordinator_.waitForGraph(topics, nodes_, startTimeoutMs_);
}

bool LockstepPacing::wait(uint64_t logTimeNs, Node& node) {
  nextLogTimeNs_ = logTimeNs;
  return node.ok();
}

Status LockstepPacing::send(RawPublisher& publisher, const std::string& bytes, Node&) {
  if (!groupFrameSets_) return coordinator_.stepSerialized(publisher, bytes, stepTimeoutMs_);
  if (coordinator_.groupOpen() &&
      (nextLogTimeNs_ != groupLogTimeNs_ || publisher.typeName() != groupType_)) {
    MC_RETURN_IF_ERROR(coordinator_.endGroup(stepTimeoutMs_));
  }
  if (!coordinator_.groupOpen()) {
    coordinator_.beginGroup();
    groupLogTimeNs_ = nextLogTimeNs_;
    groupType_ = publisher.typeName();
  }
  return coordinator_.addToGroup(publisher, bytes);
}

Status LockstepPacing::sendClock(RawPublisher& publisher, const google::protobuf::Message& clock,
                                 Node&) {
  MC_RETURN_IF_ERROR(coordinator_.endGroup(stepTimeoutMs_));
  return coordinator_.step(publisher, clock, stepTimeoutMs_);
}

Status LockstepPacing::finish(Node&) { return coordinator_.endGroup(stepTimeoutMs_); }

}  // namespace modelcap::bagtools
