// Verbs that look at and talk to a live graph: master, node, topic, graph.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <set>

#include "commands.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/dynamic.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/type_support.hpp"

namespace modelcap::cli {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void onStop(int) {
  g_stop = true;
}

void installStop() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = onStop;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

Result<msgs::GraphState> graph(const Globals& g) {
  return queryMaster(masterAddress(g.master), g.timeoutMs);
}

const msgs::TopicState* findTopic(const msgs::GraphState& s, const std::string& name) {
  for (const auto& t : s.topics())
    if (t.name() == name) return &t;
  return nullptr;
}

std::string topicType(const msgs::TopicState& t) {
  std::set<std::string> types;
  for (const auto& p : t.publishers()) types.insert(p.type());
  if (types.empty()) {
    for (const auto& s : t.subscribers())
      if (s.type() != "*") types.insert(s.type());
  }
  return types.empty() ? "(unknown)" : join({types.begin(), types.end()}, ", ");
}

// A node for the CLI's own subscriptions and publications.
NodeOptions cliNode(const Globals& g, const std::string& role) {
  return toolNode(g, "/_modelcap_cli", role);
}

std::string unknownTopic(const msgs::GraphState& s, const std::string& topic) {
  std::vector<std::string> names;
  for (const auto& t : s.topics()) names.push_back(t.name());
  return str("unknown topic '", topic, "'",
             names.empty() ? std::string(" (the graph has no topics)")
                           : str(" (topics: ", join(names, ", "), ")"),
             "; see 'modelcap topic list'");
}

// ---- master ---------------------------------------------------------------------------

int runMasterVerb(const Globals& g, bool verbose) {
  installStop();
  MasterOptions opts;
  opts.address = masterAddress(g.master);
  opts.verbose = verbose;
  Status s = runMaster(opts, g_stop, [](const std::string& bound) {
    std::printf("modelcap master: listening on %s\n", bound.c_str());
    std::fflush(stdout);
  });
  if (!s.isOk()) return fail(s.message());
  return 0;
}

// ---- node -----------------------------------------------------------------------------

int nodeList(const Globals& g) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  std::vector<std::string> names;
  for (const auto& n : s->nodes()) names.push_back(n.name());
  std::sort(names.begin(), names.end());
  for (const auto& n : names) std::printf("%s\n", n.c_str());
  return 0;
}

int nodeInfo(const Globals& g, const std::string& rawName) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  const std::string name = absoluteName(rawName);
  const msgs::NodeInfo* node = nullptr;
  for (const auto& n : s->nodes())
    if (n.name() == name) node = &n;
  if (!node) return fail(str("unknown node '", name, "'; see 'modelcap node list'"));
  std::printf("node: %s\nhost: %s\npid: %d\nheartbeat timeout: %u ms\n", node->name().c_str(),
              node->host().c_str(), node->pid(), node->heartbeat_timeout_ms());
  std::printf("publications:\n");
  for (const auto& t : s->topics())
    for (const auto& p : t.publishers())
      if (p.node() == name)
        std::printf("  %s [%s] %s\n", t.name().c_str(), p.type().c_str(), p.tcp_endpoint().c_str());
  std::printf("subscriptions:\n");
  for (const auto& t : s->topics())
    for (const auto& sub : t.subscribers())
      if (sub.node() == name) std::printf("  %s [%s]\n", t.name().c_str(), sub.type().c_str());
  return 0;
}

// ---- topic ----------------------------------------------------------------------------

int topicList(const Globals& g, bool verbose) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  for (const auto& t : s->topics()) {
    if (verbose) {
      std::printf("%s [%s] %d publisher(s), %d subscriber(s)\n", t.name().c_str(),
                  topicType(t).c_str(), t.publishers_size(), t.subscribers_size());
    } else {
      std::printf("%s\n", t.name().c_str());
    }
  }
  return 0;
}

int topicInfo(const Globals& g, const std::string& rawTopic) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  const std::string topic = absoluteName(rawTopic);
  const msgs::TopicState* t = findTopic(*s, topic);
  if (!t) return fail(unknownTopic(*s, topic));
  std::map<uint64_t, msgs::PublisherStats> ps;
  std::map<uint64_t, msgs::SubscriberStats> ss;
  for (const auto& x : t->publisher_stats()) ps[x.id()] = x;
  for (const auto& x : t->subscriber_stats()) ss[x.id()] = x;
  std::printf("topic: %s\ntype: %s\n", t->name().c_str(), topicType(*t).c_str());
  std::printf("publishers: %d\n", t->publishers_size());
  for (const auto& p : t->publishers()) {
    const auto& st = ps[p.id()];
    const char* rel = p.qos().reliability() == msgs::RELIABLE ? "reliable" : "best-effort";
    std::printf("  %s (%s%s) %s | sent %llu (%s), send failures %llu\n", p.node().c_str(), rel,
                p.qos().latch_depth() ? str(", latched ", p.qos().latch_depth()).c_str() : "",
                p.tcp_endpoint().c_str(), static_cast<unsigned long long>(st.sent()),
                humanBytes(static_cast<double>(st.bytes())).c_str(),
                static_cast<unsigned long long>(st.send_failures()));
  }
  std::printf("subscribers: %d\n", t->subscribers_size());
  for (const auto& sub : t->subscribers()) {
    const auto& st = ss[sub.id()];
    std::printf("  %s [%s] | received %llu (%s), gaps %llu, type errors %llu, dropped %llu\n",
                sub.node().c_str(), sub.type().c_str(),
                static_cast<unsigned long long>(st.received()),
                humanBytes(static_cast<double>(st.bytes())).c_str(),
                static_cast<unsigned long long>(st.gaps()),
                static_cast<unsigned long long>(st.type_errors()),
                static_cast<unsigned long long>(st.dropped()));
  }
  return 0;
}

int topicEcho(const Globals& g, const std::string& rawTopic, int count, bool json) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  const std::string topic = absoluteName(rawTopic);
  if (!findTopic(*s, topic)) {
    std::fprintf(stderr, "modelcap: no publisher on %s yet; waiting (Ctrl-C to stop)\n",
                 topic.c_str());
  }
  Node node(cliNode(g, "echo"));
  DynamicTypes types;
  int printed = 0;
  int failures = 0;
  auto sub = node.subscribeRaw(topic, [&](const RawMessage& m) {
    if (count > 0 && printed >= count) return;
    if (m.info.publisher) (void)types.addDescriptorSet(m.info.publisher->descriptor_set());
    auto msg = types.decode(m.info.type, m.data, m.size);
    if (!msg) {
      if (failures++ == 0) std::fprintf(stderr, "modelcap: %s\n", msg.status().message().c_str());
      return;
    }
    if (json) {
      std::printf("%s\n", toJson(**msg).c_str());
    } else {
      std::printf("%s---\n", toText(**msg).c_str());
    }
    std::fflush(stdout);
    ++printed;
  });
  if (!sub) return fail(sub.status().message());
  while (node.ok() && (count <= 0 || printed < count)) node.spinOnce(100);
  return 0;
}

// Receive statistics over a sliding window, printed once a second (hz, bw).
int topicRate(const Globals& g, const std::string& rawTopic, bool bandwidth, int window,
              int reports) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  const std::string topic = absoluteName(rawTopic);
  if (!findTopic(*s, topic)) return fail(unknownTopic(*s, topic));
  Node node(cliNode(g, bandwidth ? "bw" : "hz"));
  using Clock = std::chrono::steady_clock;
  std::deque<std::pair<double, size_t>> samples;  // (receive time s, bytes)
  auto sub = node.subscribeRaw(
      topic,
      [&](const RawMessage& m) {
        double t = std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
        samples.emplace_back(t, m.size);
        while (static_cast<int>(samples.size()) > window) samples.pop_front();
      },
      QoS::reliable());
  if (!sub) return fail(sub.status().message());
  int printed = 0;
  auto next = Clock::now() + std::chrono::seconds(1);
  while (node.ok() && (reports <= 0 || printed < reports)) {
    node.spinOnce(50);
    if (Clock::now() < next) continue;
    next += std::chrono::seconds(1);
    ++printed;
    if (samples.size() < 2) {
      std::printf("no new messages\n");
      std::fflush(stdout);
      continue;
    }
    double span = samples.back().first - samples.front().first;
    size_t n = samples.size();
    if (bandwidth) {
      double total = 0, mn = 1e300, mx = 0;
      for (auto& [t, b] : samples) {
        total += static_cast<double>(b);
        mn = std::min(mn, static_cast<double>(b));
        mx = std::max(mx, static_cast<double>(b));
      }
      std::printf("average: %s/s  mean: %s  min: %s  max: %s  window: %zu\n",
                  humanBytes(span > 0 ? total / span : 0).c_str(),
                  humanBytes(total / static_cast<double>(n)).c_str(), humanBytes(mn).c_str(),
                  humanBytes(mx).c_str(), n);
    } else {
      double mn = 1e300, mx = 0, sum = 0, sq = 0;
      for (size_t i = 1; i < n; ++i) {
        double d = samples[i].first - samples[i - 1].first;
        mn = std::min(mn, d);
        mx = std::max(mx, d);
        sum += d;
        sq += d * d;
      }
      double mean = sum / static_cast<double>(n - 1);
      double sd = std::sqrt(std::max(0.0, sq / static_cast<double>(n - 1) - mean * mean));
      std::printf("average rate: %.3f Hz  min: %.3fs  max: %.3fs  std dev: %.5fs  window: %zu\n",
                  mean > 0 ? 1.0 / mean : 0.0, mn, mx, sd, n);
    }
    std::fflush(stdout);
  }
  return 0;
}

// --rate: 0 (as fast as possible) or a finite rate a clock can keep, said in those words.
CLI::Validator publishRate() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double r = std::strtod(text.c_str(), &end);
        const bool number = end != text.c_str() && *end == '\0' && std::isfinite(r);
        if (number && (r == 0 || (r >= 1e-3 && r <= 1e6))) return "";
        return str("'", text,
                   "' is not a rate: give 0 (as fast as possible) or a number of "
                   "messages per second between 0.001 and 1000000");
      },
      "RATE");
}

int topicPub(const Globals& g, const std::string& rawTopic, const std::string& type,
             const std::string& text, int count, double rate, bool latch) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  const std::string topic = absoluteName(rawTopic);
  DynamicTypes types;
  for (const auto& t : s->topics())
    for (const auto& p : t.publishers())
      if (p.type() == type) (void)types.addDescriptorSet(p.descriptor_set());
  auto proto = types.prototype(type);
  if (!proto) return fail(proto.status().message());
  std::unique_ptr<google::protobuf::Message> msg((*proto)->New());
  Status parsed = fromText(text, msg.get());
  if (!parsed.isOk()) return fail(parsed.message());
  {
    // Text format takes escapes such as "\xff" that make a string field invalid UTF-8, which
    // every typed subscriber would refuse: check that the message parses back as it is sent.
    std::string bytes;
    msg->SerializeToString(&bytes);
    std::unique_ptr<google::protobuf::Message> back(msg->New());
    if (!back->ParseFromString(bytes)) {
      return fail(str("this ", type,
                      " would not parse on the subscribers' side (a string "
                      "field holds bytes that are not UTF-8; use a bytes field or escape "
                      "only valid UTF-8)"));
    }
  }
  if (const auto* t = findTopic(*s, topic)) {
    std::string existing = topicType(*t);
    if (existing != "(unknown)" && existing != type) {
      return fail(str("topic ", topic, " already carries ", existing, ", not ", type));
    }
  }
  Node node(cliNode(g, "pub"));
  QoS qos = latch ? QoS::latched(1) : QoS::reliable();
  auto pub = node.advertiseRaw(topic, typeInfo(msg->GetDescriptor()), qos);
  if (!pub) return fail(pub.status().message());
  using Clock = std::chrono::steady_clock;
  auto next = Clock::now();
  const auto period =
      rate > 0
          ? std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate))
          : Clock::duration::zero();
  for (int i = 0; (count <= 0 || i < count) && node.ok(); ++i) {
    if (i > 0 && rate > 0) {
      next += period;
      while (node.ok() && Clock::now() < next) {
        auto left = std::chrono::duration_cast<std::chrono::milliseconds>(next - Clock::now());
        node.spinOnce(static_cast<int>(std::max<int64_t>(0, left.count())));
      }
    }
    Status st = pub->publish(*msg);
    if (!st.isOk()) return fail(st.message());
  }
  if (latch) {
    std::fprintf(stderr, "modelcap: latched on %s; Ctrl-C to stop\n", topic.c_str());
    node.spin();
  }
  return 0;
}

// ---- graph ----------------------------------------------------------------------------

int graphVerb(const Globals& g, bool dot) {
  auto s = graph(g);
  if (!s) return fail(s.status().message());
  if (dot) {
    std::printf("digraph modelcap {\n  rankdir=LR;\n");
    for (const auto& n : s->nodes()) std::printf("  \"%s\" [shape=ellipse];\n", n.name().c_str());
    for (const auto& t : s->topics()) {
      std::printf("  \"%s\" [shape=box, label=\"%s\\n%s\"];\n", t.name().c_str(), t.name().c_str(),
                  topicType(t).c_str());
      std::set<std::string> pubs, subs;
      for (const auto& p : t.publishers()) pubs.insert(p.node());
      for (const auto& sub : t.subscribers()) subs.insert(sub.node());
      for (const auto& p : pubs) std::printf("  \"%s\" -> \"%s\";\n", p.c_str(), t.name().c_str());
      for (const auto& sub : subs)
        std::printf("  \"%s\" -> \"%s\";\n", t.name().c_str(), sub.c_str());
    }
    std::printf("}\n");
    return 0;
  }
  std::printf("nodes (%d):\n", s->nodes_size());
  for (const auto& n : s->nodes())
    std::printf("  %s (pid %d on %s)\n", n.name().c_str(), n.pid(), n.host().c_str());
  std::printf("topics (%d):\n", s->topics_size());
  for (const auto& t : s->topics()) {
    std::set<std::string> pubs, subs;
    for (const auto& p : t.publishers()) pubs.insert(p.node());
    for (const auto& sub : t.subscribers()) subs.insert(sub.node());
    std::printf("  %s [%s]\n    from: %s\n    to:   %s\n", t.name().c_str(), topicType(t).c_str(),
                pubs.empty() ? "-" : join({pubs.begin(), pubs.end()}, ", ").c_str(),
                subs.empty() ? "-" : join({subs.begin(), subs.end()}, ", ").c_str());
  }
  return 0;
}

}  // namespace

void addMasterCommand(CLI::App& app, Globals& g, Runner& run) {
  auto* cmd = app.add_subcommand("master", "Run the graph master (registry of nodes and topics)");
  auto verbose = std::make_shared<bool>(false);
  cmd->add_flag("-v,--verbose", *verbose, "Log every registration");
  cmd->callback(
      [&g, &run, verbose] { run = [&g, verbose] { return runMasterVerb(g, *verbose); }; });
}

void addGraphCommands(CLI::App& app, Globals& g, Runner& run) {
  // node
  auto* node = app.add_subcommand("node", "Nodes of the running graph");
  node->require_subcommand(1);
  auto* nlist = node->add_subcommand("list", "List the registered nodes");
  nlist->callback([&] { run = [&g] { return nodeList(g); }; });
  auto* ninfo = node->add_subcommand("info", "Show a node's host, pid and topics");
  auto nname = std::make_shared<std::string>();
  ninfo->add_option("NAME", *nname, "Node name, e.g. /segmenter")->required();
  ninfo->callback([&, nname] { run = [&g, nname] { return nodeInfo(g, *nname); }; });

  // topic
  auto* topic = app.add_subcommand("topic", "Topics of the running graph");
  topic->require_subcommand(1);
  auto* tlist = topic->add_subcommand("list", "List the topics");
  auto tv = std::make_shared<bool>(false);
  tlist->add_flag("-v,--verbose", *tv, "With type and publisher/subscriber counts");
  tlist->callback([&, tv] { run = [&g, tv] { return topicList(g, *tv); }; });

  auto* tinfo =
      topic->add_subcommand("info", "Type, publishers, subscribers, message and gap counts");
  auto tname = std::make_shared<std::string>();
  tinfo->add_option("TOPIC", *tname, "Topic name")->required();
  tinfo->callback([&, tname] { run = [&g, tname] { return topicInfo(g, *tname); }; });

  struct Echo {
    std::string topic;
    int count = 0;
    bool json = false;
  };
  auto echo = std::make_shared<Echo>();
  auto* techo = topic->add_subcommand("echo", "Print the messages of a topic (any type)");
  techo->add_option("TOPIC", echo->topic, "Topic name")->required();
  techo->add_option("-n,--count", echo->count, "Stop after N messages (0: until Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  techo->add_flag("--json", echo->json, "One JSON object per line");
  techo->callback([&, echo] {
    run = [&g, echo] { return topicEcho(g, echo->topic, echo->count, echo->json); };
  });

  struct Rate {
    std::string topic;
    int window = 1000;
    int reports = 0;
  };
  for (bool bw : {false, true}) {
    auto r = std::make_shared<Rate>();
    auto* t = topic->add_subcommand(bw ? "bw" : "hz",
                                    bw ? "Bandwidth of a topic" : "Publishing rate of a topic");
    t->add_option("TOPIC", r->topic, "Topic name")->required();
    t->add_option("-w,--window", r->window, "Messages in the sliding window")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    t->add_option("--reports", r->reports, "Stop after N reports (0: until Ctrl-C)")
        ->check(CLI::NonNegativeNumber);
    t->callback([&, r, bw] {
      run = [&g, r, bw] { return topicRate(g, r->topic, bw, r->window, r->reports); };
    });
  }

  struct Pub {
    std::string topic, type, text;
    int count = 1;
    double rate = 10.0;
    bool latch = false;
  };
  auto pub = std::make_shared<Pub>();
  auto* tpub = topic->add_subcommand("pub", "Publish messages given in Protobuf text format");
  tpub->add_option("TOPIC", pub->topic, "Topic name")->required();
  tpub->add_option("TYPE", pub->type, "Full type name, e.g. modelcap.msgs.Header")->required();
  tpub->add_option("TEXT", pub->text, "The message in text format, e.g. 'frame_id: \"x\"'")
      ->required();
  tpub->add_option("-n,--count", pub->count, "How many times (0: until Ctrl-C)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  tpub->add_option("-r,--rate", pub->rate, "Messages per second (0: as fast as possible)")
      ->check(publishRate())
      ->capture_default_str();
  tpub->add_flag("--latch", pub->latch, "Latch the message for late subscribers and keep running");
  tpub->callback([&, pub] {
    run = [&g, pub] {
      return topicPub(g, pub->topic, pub->type, pub->text, pub->count, pub->rate, pub->latch);
    };
  });

  // graph
  auto* gr = app.add_subcommand("graph", "Show nodes and the topics between them");
  auto dot = std::make_shared<bool>(false);
  gr->add_flag("--dot", *dot, "Graphviz dot output");
  gr->callback([&, dot] { run = [&g, dot] { return graphVerb(g, *dot); }; });
}

}  // namespace modelcap::cli
