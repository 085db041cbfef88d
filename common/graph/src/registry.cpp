#include "modelcap/graph/registry.hpp"

#include <cctype>
#include <set>

#include "modelcap/core/strings.hpp"
#include "modelcap/graph/names.hpp"

namespace modelcap {
namespace {

// Visible ASCII only: what the master stores is printed by `node list` and `graph`, so a
// newline or an escape sequence in a name must never get in.
bool printable(const std::string& s) {
  for (unsigned char c : s)
    if (c < 0x21 || c > 0x7e) return false;
  return true;
}

Status checkName(const char* what, const std::string& name) {
  if (name.size() > kMaxGraphNameBytes)
    return invalidArgument(str(what, " name is longer than ", kMaxGraphNameBytes, " bytes"));
  if (!printable(name) || name.empty() || name[0] != '/')
    return invalidArgument(str(what, " name must be an absolute graph name of visible characters"));
  if (Status s = validateName(name); !s.isOk())
    return invalidArgument(str(what, " name: ", s.message()));
  return Status::ok();
}

Status checkType(const std::string& type) {
  if (type.empty() || type == "*") return Status::ok();
  if (type.size() > kMaxGraphNameBytes) return invalidArgument("type name too long");
  for (unsigned char c : type)
    if (!(std::isalnum(c) || c == '_' || c == '.'))
      return invalidArgument("type must be a full Protobuf type name (letters, digits, '_', '.')");
  return Status::ok();
}

Status checkEndpoint(const std::string& ep, const char* scheme) {
  if (ep.empty()) return Status::ok();
  if (ep.size() > kMaxEndpointBytes || !printable(ep) || ep.rfind(scheme, 0) != 0)
    return invalidArgument(str("endpoint must be ", scheme, "... of visible characters, at most ",
                               kMaxEndpointBytes, " bytes"));
  return Status::ok();
}

// What a request may carry; anything else is refused before it is stored or passed on.
Status checkRequest(const msgs::MasterRequest& req) {
  switch (req.body_case()) {
    case msgs::MasterRequest::kRegisterNode: {
      const auto& n = req.register_node().node();
      MC_RETURN_IF_ERROR(checkName("node", n.name()));
      if (n.host().size() > kMaxEndpointBytes || !printable(n.host()) ||
          n.host_id().size() > 2 * kMaxEndpointBytes || !printable(n.host_id()))
        return invalidArgument("host and host id must be visible characters of bounded length");
      if (n.heartbeat_timeout_ms() != 0 && (n.heartbeat_timeout_ms() < kMinHeartbeatTimeoutMs ||
                                            n.heartbeat_timeout_ms() > kMaxHeartbeatTimeoutMs))
        return invalidArgument(str("heartbeat timeout must be ", kMinHeartbeatTimeoutMs, "..",
                                   kMaxHeartbeatTimeoutMs, " ms"));
      return Status::ok();
    }
    case msgs::MasterRequest::kUnregisterNode:
      return checkName("node", req.unregister_node().name());
    case msgs::MasterRequest::kHeartbeat:
      return checkName("node", req.heartbeat().name());
    case msgs::MasterRequest::kAdvertise: {
      const auto& a = req.advertise();
      MC_RETURN_IF_ERROR(checkName("node", a.node()));
      MC_RETURN_IF_ERROR(checkName("topic", a.publisher().topic()));
      MC_RETURN_IF_ERROR(checkType(a.publisher().type()));
      MC_RETURN_IF_ERROR(checkEndpoint(a.publisher().tcp_endpoint(), "tcp://"));
      MC_RETURN_IF_ERROR(checkEndpoint(a.publisher().ipc_endpoint(), "ipc://"));
      if (a.publisher().descriptor_set().size() > kMaxDescriptorSetBytes)
        return invalidArgument(str("descriptor set of ", a.publisher().descriptor_set().size(),
                                   " bytes is over the ", kMaxDescriptorSetBytes, " bound"));
      return Status::ok();
    }
    case msgs::MasterRequest::kUnadvertise:
      return checkName("node", req.unadvertise().node());
    case msgs::MasterRequest::kSubscribe: {
      const auto& s = req.subscribe();
      MC_RETURN_IF_ERROR(checkName("node", s.node()));
      MC_RETURN_IF_ERROR(checkName("topic", s.subscriber().topic()));
      return checkType(s.subscriber().type());
    }
    case msgs::MasterRequest::kUnsubscribe:
      return checkName("node", req.unsubscribe().node());
    case msgs::MasterRequest::kGraphQuery:
    case msgs::MasterRequest::BODY_NOT_SET:
      return Status::ok();
  }
  return Status::ok();
}

}  // namespace

msgs::MasterReply Registry::makeReply(const msgs::MasterRequest& request) const {
  msgs::MasterReply reply;
  reply.set_request_id(request.request_id());
  reply.set_master_instance(instance_);
  reply.set_ok(true);
  return reply;
}

msgs::MasterReply Registry::makeEvent() const {
  msgs::MasterReply ev;
  ev.set_master_instance(instance_);
  ev.set_ok(true);
  return ev;
}

const Registry::NodeEntry* Registry::nodeOf(const std::string& name) const {
  auto it = nodes_.find(name);
  return it == nodes_.end() ? nullptr : &it->second;
}

std::vector<Outgoing> Registry::handle(const std::string& peer, const msgs::MasterRequest& req,
                                       int64_t nowMs) {
  std::vector<Outgoing> out;
  out.push_back({peer, makeReply(req)});
  msgs::MasterReply& reply = out.front().reply;
  if (Status s = checkRequest(req); !s.isOk()) {
    reply.set_ok(false);
    reply.set_error(str("the master refused this request: ", s.message()));
    return out;
  }

  // Every request but registration and queries comes from a registered node instance.
  auto known = [&](const std::string& name) {
    auto it = nodes_.find(name);
    if (it == nodes_.end()) {
      reply.set_ok(false);
      reply.set_reregister(true);
      reply.set_error(str("node '", name, "' is not registered with this master"));
      return false;
    }
    it->second.lastSeenMs = nowMs;
    it->second.peer = peer;  // a reconnect gives the node a new routing id
    return true;
  };

  switch (req.body_case()) {
    case msgs::MasterRequest::kRegisterNode: {
      const auto& info = req.register_node().node();
      if (info.name().empty()) {
        reply.set_ok(false);
        reply.set_error("a node must have a name");
        break;
      }
      auto it = nodes_.find(info.name());
      if (it != nodes_.end() && it->second.info.instance() != info.instance()) {
        // A new process took the name (a respawn): the old one's registrations go.
        removeNode(info.name(), out);
      }
      NodeEntry& e = nodes_[info.name()];
      e.info = info;
      e.peer = peer;
      e.lastSeenMs = nowMs;
      break;
    }
    case msgs::MasterRequest::kUnregisterNode: {
      const auto& u = req.unregister_node();
      auto it = nodes_.find(u.name());
      if (it != nodes_.end() && it->second.info.instance() == u.instance()) {
        // Its publishers' final counters: subscribers learn where each stream ended.
        for (const auto& st : u.publishers()) {
          auto p = publishers_.find(st.id());
          if (p != publishers_.end() && p->second.node() == u.name()) publisherStats_[st.id()] = st;
        }
        removeNode(u.name(), out);
      }
      break;
    }
    case msgs::MasterRequest::kHeartbeat: {
      const auto& hb = req.heartbeat();
      auto it = nodes_.find(hb.name());
      if (it == nodes_.end() || it->second.info.instance() != hb.instance()) {
        reply.set_ok(false);
        reply.set_reregister(true);
        reply.set_error(str("node '", hb.name(), "' is not registered with this master"));
        break;
      }
      it->second.lastSeenMs = nowMs;
      it->second.peer = peer;
      it->second.info.set_spinning(hb.spinning());
      for (const auto& s : hb.publishers())
        if (publishers_.count(s.id())) publisherStats_[s.id()] = s;
      for (const auto& s : hb.subscribers())
        if (subscribers_.count(s.id())) subscriberStats_[s.id()] = s;
      break;
    }
    case msgs::MasterRequest::kAdvertise: {
      const auto& a = req.advertise();
      if (!known(a.node())) break;
      msgs::PublisherInfo info = a.publisher();
      info.set_node(a.node());
      bool isNew = publishers_.count(info.id()) == 0;
      publishers_[info.id()] = info;
      auto* matches = reply.mutable_matches();
      for (const auto& [id, sub] : subscribers_) {
        if (sub.topic() != info.topic()) continue;
        *matches->add_subscribers() = sub;
        if (!isNew) continue;
        const NodeEntry* n = nodeOf(sub.node());
        if (!n) continue;
        msgs::MasterReply ev = makeEvent();
        *ev.mutable_publisher_up() = info;
        out.push_back({n->peer, ev});
      }
      break;
    }
    case msgs::MasterRequest::kUnadvertise: {
      if (!known(req.unadvertise().node())) break;
      removePublisher(req.unadvertise().id(), out);
      break;
    }
    case msgs::MasterRequest::kSubscribe: {
      const auto& s = req.subscribe();
      if (!known(s.node())) break;
      msgs::SubscriberInfo info = s.subscriber();
      info.set_node(s.node());
      bool isNew = subscribers_.count(info.id()) == 0;
      subscribers_[info.id()] = info;
      auto* matches = reply.mutable_matches();
      for (const auto& [id, pub] : publishers_) {
        if (pub.topic() != info.topic()) continue;
        *matches->add_publishers() = pub;
        if (!isNew) continue;
        const NodeEntry* n = nodeOf(pub.node());
        if (!n) continue;
        msgs::MasterReply ev = makeEvent();
        *ev.mutable_subscriber_up() = info;
        out.push_back({n->peer, ev});
      }
      break;
    }
    case msgs::MasterRequest::kUnsubscribe: {
      if (!known(req.unsubscribe().node())) break;
      removeSubscriber(req.unsubscribe().id(), out);
      break;
    }
    case msgs::MasterRequest::kGraphQuery:
      *reply.mutable_graph() = state();
      break;
    case msgs::MasterRequest::BODY_NOT_SET:
      reply.set_ok(false);
      reply.set_error("empty request");
      break;
  }
  return out;
}

void Registry::removePublisher(uint64_t id, std::vector<Outgoing>& out) {
  auto it = publishers_.find(id);
  if (it == publishers_.end()) return;
  msgs::PublisherInfo info = it->second;
  publishers_.erase(it);
  if (auto st = publisherStats_.find(id); st != publisherStats_.end()) {
    info.set_final_seq(st->second.last_seq());  // as of its last heartbeat or unregistration
    publisherStats_.erase(st);
  }
  std::set<std::string> told;
  for (const auto& [sid, sub] : subscribers_) {
    if (sub.topic() != info.topic() || !told.insert(sub.node()).second) continue;
    const NodeEntry* n = nodeOf(sub.node());
    if (!n) continue;
    msgs::MasterReply ev = makeEvent();
    *ev.mutable_publisher_down() = info;
    out.push_back({n->peer, ev});
  }
}

void Registry::removeSubscriber(uint64_t id, std::vector<Outgoing>& out) {
  auto it = subscribers_.find(id);
  if (it == subscribers_.end()) return;
  msgs::SubscriberInfo info = it->second;
  subscribers_.erase(it);
  subscriberStats_.erase(id);
  std::set<std::string> told;
  for (const auto& [pid, pub] : publishers_) {
    if (pub.topic() != info.topic() || !told.insert(pub.node()).second) continue;
    const NodeEntry* n = nodeOf(pub.node());
    if (!n) continue;
    msgs::MasterReply ev = makeEvent();
    *ev.mutable_subscriber_down() = info;
    out.push_back({n->peer, ev});
  }
}

void Registry::removeNode(const std::string& name, std::vector<Outgoing>& out) {
  std::vector<uint64_t> pubs, subs;
  for (const auto& [id, p] : publishers_)
    if (p.node() == name) pubs.push_back(id);
  for (const auto& [id, s] : subscribers_)
    if (s.node() == name) subs.push_back(id);
  for (auto id : pubs) removePublisher(id, out);
  for (auto id : subs) removeSubscriber(id, out);
  nodes_.erase(name);
}

std::vector<Outgoing> Registry::expire(int64_t nowMs) {
  std::vector<Outgoing> out;
  std::vector<std::string> dead;
  for (const auto& [name, e] : nodes_) {
    int64_t timeout = e.info.heartbeat_timeout_ms() ? e.info.heartbeat_timeout_ms() : 2000;
    if (nowMs - e.lastSeenMs > timeout) dead.push_back(name);
  }
  for (const auto& name : dead) removeNode(name, out);
  return out;
}

msgs::GraphState Registry::state() const {
  msgs::GraphState g;
  g.set_master_instance(instance_);
  for (const auto& [name, e] : nodes_) *g.add_nodes() = e.info;
  std::map<std::string, msgs::TopicState> topics;
  for (const auto& [id, p] : publishers_) {
    auto& t = topics[p.topic()];
    t.set_name(p.topic());
    *t.add_publishers() = p;
    auto st = publisherStats_.find(id);
    if (st != publisherStats_.end()) *t.add_publisher_stats() = st->second;
  }
  for (const auto& [id, s] : subscribers_) {
    auto& t = topics[s.topic()];
    t.set_name(s.topic());
    *t.add_subscribers() = s;
    auto st = subscriberStats_.find(id);
    if (st != subscriberStats_.end()) *t.add_subscriber_stats() = st->second;
  }
  for (auto& [name, t] : topics) *g.add_topics() = std::move(t);
  return g;
}

}  // namespace modelcap
