// `modelcap bag`: record a live graph into MCAP files, look into them, play them back.
// The logic lives in modelcap_bagtools; this file parses options and prints.
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <regex>
#include <set>

#include "commands.hpp"
#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/lockstep.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node.hpp"

namespace modelcap::cli {
namespace {

NodeOptions bagNode(const Globals& g, const std::string& role) {
  return toolNode(g, "/_modelcap_bag", role);
}

// ---- record ---------------------------------------------------------------------------

struct RecordArgs {
  std::string output;
  std::vector<std::string> topics;
  bool all = false;
  std::string exclude;
  std::string compression = "zstd";
  uint64_t chunkSize = 1ull << 20;
  uint64_t splitSize = 0;
  double flushInterval = 1.0;
  double fsyncInterval = 0;
  double latchedWait = 3.0;
  bool foxglove = false;
};

int bagRecord(const Globals& g, const RecordArgs& a) {
  if (a.topics.empty() && !a.all)
    return fail(
        "give the topics to record (e.g. 'modelcap bag record -o run.mcap /chatter') or --all");
  std::optional<std::regex> exclude;
  if (!a.exclude.empty()) {
    try {
      exclude.emplace(a.exclude, std::regex::ECMAScript);
    } catch (const std::regex_error& e) {
      return fail(str("--exclude '", a.exclude, "' is not a valid regular expression: ", e.what()));
    }
  }
  auto comp = bag::parseCompression(a.compression == "none" ? "" : a.compression);
  if (!comp) return fail(str("--compression must be zstd, lz4 or none, not '", a.compression, "'"));
  if (a.chunkSize == 0) return fail("--chunk-size must be at least 1 byte");
  bagtools::RecordOptions ro;
  ro.path = a.output;
  ro.compression = *comp;
  ro.chunkSize = a.chunkSize;
  ro.splitBytes = a.splitSize;
  ro.fsyncIntervalSec = a.fsyncInterval;
  auto rec = bagtools::BagRecorder::open(ro);
  if (!rec) return fail(str("cannot record to ", a.output, ": ", rec.status().message()));

  Node node(bagNode(g, "record"));
  const std::string master = masterAddress(g.master);
  std::set<std::string> subscribed;
  std::vector<Subscription> subs;
  uint64_t writeErrors = 0;
  auto excluded = [&](const std::string& t) { return exclude && std::regex_search(t, *exclude); };
  auto subscribe = [&](const std::string& topic) -> Status {
    if (subscribed.count(topic) || excluded(topic)) return Status::ok();
    auto sub = node.subscribeRaw(
        topic,
        [&](const RawMessage& m) {
          const bagtools::IncomingMessage in = bagtools::incomingFrom(m, node.now());
          Status s = bagtools::writeWithFoxglove(**rec, in, a.foxglove);
          if (!s.isOk() && writeErrors++ == 0)
            std::fprintf(stderr, "modelcap: recording %s: %s\n", in.topic.c_str(),
                         s.message().c_str());
        },
        QoS::reliable());
    if (!sub) return sub.status();
    subscribed.insert(topic);
    subs.push_back(*sub);
    return Status::ok();
  };
  for (const auto& t : a.topics) {
    Status s = subscribe(absoluteName(t));
    if (!s.isOk()) return fail(str("cannot subscribe to ", t, ": ", s.message()));
  }
  auto discover = [&] {
    auto graph = queryMaster(master, 300);
    if (!graph) return;
    for (const auto& t : graph->topics()) {
      if (t.publishers_size() == 0 || subscribed.count(t.name()) || excluded(t.name())) continue;
      Status s = subscribe(t.name());
      if (!s.isOk())
        std::fprintf(stderr, "modelcap: cannot subscribe to %s: %s\n", t.name().c_str(),
                     s.message().c_str());
    }
  };
  if (a.all) {
    discover();
    node.createTimer(std::chrono::milliseconds(500), discover);
  }
  if (a.flushInterval > 0) {
    node.createTimer(std::chrono::duration_cast<std::chrono::nanoseconds>(
                         std::chrono::duration<double>(a.flushInterval)),
                     [&] {
                       Status s = (*rec)->flush();
                       if (!s.isOk() && writeErrors++ == 0)
                         std::fprintf(stderr, "modelcap: writing %s: %s\n", a.output.c_str(),
                                      s.message().c_str());
                     });
  }
  std::printf("recording to %s (Ctrl-C to stop)\n", a.output.c_str());
  std::fflush(stdout);
  node.spin();
  // A latched message published before the recorder subscribed reaches it only when its
  // publisher's loop answers the subscription, which a busy node may do after Ctrl-C: the
  // recording ends once every latched publisher of a recorded topic that has published has
  // delivered, within a bound.
  const int latchedWaitMs = static_cast<int>(a.latchedWait * 1000);
  std::vector<std::string> latchedMissing;
  if (latchedWaitMs > 0) {
    auto graph = queryMaster(master, std::min(latchedWaitMs, 1000));
    struct Awaited {
      const Subscription* sub;
      uint64_t publisher;
      std::string what;
    };
    std::vector<Awaited> awaited;
    if (graph) {
      for (const auto& sub : subs) {
        for (const auto& t : graph->topics()) {
          if (t.name() != sub.topic()) continue;
          for (const auto& p : t.publishers()) {
            if (p.qos().latch_depth() == 0) continue;
            bool published = true;  // unknown until its first heartbeat: assume it has
            for (const auto& st : t.publisher_stats())
              if (st.id() == p.id()) published = st.sent() > 0;
            if (published) awaited.push_back({&sub, p.id(), str(t.name(), " from ", p.node())});
          }
        }
      }
    }
    auto missing = [&] {
      latchedMissing.clear();
      for (const auto& w : awaited)
        if (!w.sub->receivedFrom(w.publisher)) latchedMissing.push_back(w.what);
      return !latchedMissing.empty();
    };
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(latchedWaitMs);
    while (missing() && std::chrono::steady_clock::now() < deadline) node.spinOnce(20);
    node.spinOnce(0);  // and whatever else has arrived by now
  }

  Status closed = (*rec)->close();
  std::printf("recorded %llu messages\n", static_cast<unsigned long long>((*rec)->totalMessages()));
  for (const auto& [topic, st] : (*rec)->topics())
    std::printf("  %s [%s]: %llu messages, %s\n", topic.c_str(), st.type.c_str(),
                static_cast<unsigned long long>(st.messages),
                humanBytes(static_cast<double>(st.bytes)).c_str());
  for (const auto& what : latchedMissing)
    std::fprintf(stderr,
                 "modelcap: warning: the latched message on %s did not arrive within "
                 "--latched-wait %.1f s (its node is busy or unreachable)\n",
                 what.c_str(), a.latchedWait);
  for (const auto& sub : subs) {
    if ((*rec)->topics().count(sub.topic())) continue;
    std::fprintf(stderr, "modelcap: warning: no message on %s (%s)\n", sub.topic().c_str(),
                 sub.connectedPublishers() > 0 ? "its publishers sent none while recording"
                                               : "no publisher appeared");
  }
  for (const auto& f : (*rec)->files()) {
    struct stat sb;
    uint64_t size = ::stat(f.c_str(), &sb) == 0 ? static_cast<uint64_t>(sb.st_size) : 0;
    std::printf("file: %s (%s)\n", f.c_str(), humanBytes(static_cast<double>(size)).c_str());
  }
  std::fflush(stdout);
  if (!closed.isOk()) return fail(str("finishing ", a.output, ": ", closed.message()));
  if (writeErrors)
    return fail(str(writeErrors, " messages could not be recorded (first error above)"));
  return 0;
}

// ---- play -----------------------------------------------------------------------------

struct PlayArgs {
  std::string file;
  double rate = 1.0;
  std::vector<std::string> topics;
  double start = 0, duration = 0;
  bool loop = false, clock = false;
  std::vector<std::string> remaps;
  double waitSubscribers = 2.0;
  bool lockstep = false;
  bool frameSets = false;
  std::vector<std::string> waitNodes;
  double stepTimeout = 30.0;
};

int bagPlay(const Globals& g, const PlayArgs& a) {
  bagtools::PlayOptions o;
  o.path = a.file;
  for (const auto& t : a.topics) o.topics.insert(absoluteName(t));
  o.startS = a.start;
  o.durationS = a.duration;
  o.loop = a.loop;
  o.clock = a.clock;
  o.waitSubscribersMs = static_cast<int>(a.waitSubscribers * 1000);
  for (const auto& r : a.remaps) {
    auto p = bagtools::parseRemap(r);
    if (!p) return fail(p.status().message());
    o.remaps[absoluteName(p->first)] = absoluteName(p->second);
  }
  {
    // Fail on an unreadable file before joining the graph.
    auto check = bag::McapReader::open(a.file);
    if (!check)
      return fail(str(a.file, ": ", check.status().message(),
                      "; 'modelcap bag recover' may rebuild a playable file"));
  }
  const bool tty = isatty(fileno(stderr));
  auto last = std::chrono::steady_clock::now();
  if (tty) {
    o.progress = [&](const bagtools::PlayProgress& p) {
      auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::milliseconds(100)) return;
      last = now;
      double at = static_cast<double>(p.logTimeNs - p.startNs) / 1e9;
      double total = static_cast<double>(p.endNs - p.startNs) / 1e9;
      std::fprintf(stderr, "\r[playing] %.2f / %.2f s  %llu messages%s   ", at, total,
                   static_cast<unsigned long long>(p.published),
                   p.pass ? str("  loop ", p.pass).c_str() : "");
    };
  }
  Node node(bagNode(g, "play"));
  // Pacing: log time / rate, or lock-step (the graph finishes each message first).
  std::unique_ptr<LockstepCoordinator> coordinator;
  std::unique_ptr<bagtools::PacingStrategy> pacing;
  if (a.lockstep) {
    o.clock = true;           // lock-step replays drive sim time
    o.waitSubscribersMs = 0;  // the coordinator waits for the whole graph instead
    coordinator = std::make_unique<LockstepCoordinator>(node);
    auto lp = std::make_unique<bagtools::LockstepPacing>(*coordinator,
                                                         static_cast<int>(a.stepTimeout * 1000));
    std::vector<std::string> nodes;
    for (const auto& n : a.waitNodes) nodes.push_back(absoluteName(n));
    lp->expectNodes(nodes, static_cast<int>(std::max(1.0, a.waitSubscribers) * 1000));
    lp->groupFrameSets(a.frameSets);
    pacing = std::move(lp);
  } else {
    pacing = std::make_unique<bagtools::RatePacing>(a.rate);
  }
  auto r = bagtools::playBag(node, o, *pacing);
  if (tty) std::fprintf(stderr, "\n");
  if (!r) return fail(r.status().message());
  for (const auto& w : r->warnings) std::fprintf(stderr, "modelcap: warning: %s\n", w.c_str());
  std::printf("played %llu messages\n", static_cast<unsigned long long>(r->published));
  for (const auto& [t, n] : r->perTopic)
    std::printf("  %s: %llu\n", t.c_str(), static_cast<unsigned long long>(n));
  std::fflush(stdout);
  return 0;
}

}  // namespace

void addBagCommand(CLI::App& app, Globals& g, Runner& run) {
  auto* bagc = app.add_subcommand("bag", "Record, inspect and play MCAP bags");
  bagc->require_subcommand(1);

  auto rec = std::make_shared<RecordArgs>();
  auto* r = bagc->add_subcommand("record", "Record topics of the running graph into an MCAP file");
  r->add_option("-o,--output", rec->output, "Output file, e.g. run.mcap")->required();
  r->add_option("TOPIC", rec->topics, "Topics to record");
  r->add_flag("-a,--all", rec->all, "Record every topic, including ones that appear later");
  r->add_option("--exclude", rec->exclude, "Regular expression of topics not to record");
  r->add_option("--compression", rec->compression, "zstd, lz4 or none")->capture_default_str();
  r->add_option("--chunk-size", rec->chunkSize, "Uncompressed bytes per chunk")
      ->capture_default_str();
  r->add_option("--split-size", rec->splitSize,
                "Start a new file (x_0.mcap, x_1.mcap, ...) after this many bytes (0: one file)");
  r->add_flag("--foxglove", rec->foxglove,
              "Also record Foxglove's schemas for images, silhouettes and calibrations (on "
              "/foxglove/<topic>, camera poses on /foxglove/tf), so Foxglove's panels show them");
  r->add_option("--latched-wait", rec->latchedWait,
                "At Ctrl-C, seconds to wait for latched messages (calibrations) that recorded "
                "topics' publishers have sent but that have not arrived yet (0: do not wait)")
      ->check(CLI::Range(0.0, 60.0))
      ->capture_default_str();
  r->add_option("--fsync-interval", rec->fsyncInterval,
                "Seconds after which the written chunks are synced to storage (fdatasync), and "
                "at the end; bounds what a power cut loses (0: the page cache decides)")
      ->check(CLI::NonNegativeNumber);
  r->add_option("--flush-interval", rec->flushInterval,
                "Seconds after which a partly filled chunk is written out anyway (0: only full "
                "chunks); bounds what a killed recorder loses")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  r->callback([&g, &run, rec] { run = [&g, rec] { return bagRecord(g, *rec); }; });

  auto infoFile = std::make_shared<std::string>();
  auto* info =
      bagc->add_subcommand("info", "Duration, topics, types, counts and compression of a bag");
  info->add_option("FILE", *infoFile, "MCAP file")->required();
  info->callback([&run, infoFile] {
    run = [infoFile] {
      auto text = bagtools::describeBag(*infoFile);
      if (!text) return fail(text.status().message());
      std::fputs(text->c_str(), stdout);
      return 0;
    };
  });

  struct Cat {
    std::string file;
    std::vector<std::string> topics;
    bool json = false;
  };
  auto cat = std::make_shared<Cat>();
  auto* c =
      bagc->add_subcommand("cat", "Print the messages of a bag (Protobuf text or JSON lines)");
  c->add_option("FILE", cat->file, "MCAP file")->required();
  c->add_option("-t,--topic", cat->topics, "Only this topic (repeatable)");
  c->add_flag("--json", cat->json, "One JSON object per line");
  c->callback([&run, cat] {
    run = [cat] {
      std::set<std::string> topics;
      for (const auto& t : cat->topics) topics.insert(absoluteName(t));
      auto n = bagtools::catBag(cat->file, topics, cat->json, stdout);
      std::fflush(stdout);
      if (!n) return fail(n.status().message());
      return 0;
    };
  });

  struct Export {
    std::string file, topic, out, format = "jsonl";
  };
  auto ex = std::make_shared<Export>();
  auto* e = bagc->add_subcommand(
      "export",
      "Write one topic as JSON lines (image-like messages also as PNG files), or the whole bag "
      "with Foxglove's image and camera schemas beside ours (--format foxglove)");
  e->add_option("FILE", ex->file, "MCAP file")->required();
  e->add_option("-t,--topic", ex->topic, "Topic to export (jsonl)");
  e->add_option("--out", ex->out, "jsonl: output folder (created); foxglove: output MCAP file")
      ->required();
  e->add_option("--format", ex->format,
                "jsonl: one topic as JSON lines; foxglove: every message, and for images, "
                "silhouettes and calibrations foxglove.CompressedImage / RawImage / "
                "CameraCalibration on /foxglove/<topic> and the cameras' poses on /foxglove/tf")
      ->check(CLI::IsMember({"jsonl", "foxglove"}))
      ->capture_default_str();
  e->callback([&run, ex] {
    run = [ex] {
      if (ex->format == "foxglove") {
        if (!ex->topic.empty()) return fail("--format foxglove exports every topic: leave out --topic");
        auto n = bagtools::exportFoxglove(ex->file, ex->out);
        if (!n) return fail(n.status().message());
        std::printf("wrote %s with %llu Foxglove messages beside the bag's own\n", ex->out.c_str(),
                    static_cast<unsigned long long>(*n));
        return 0;
      }
      if (ex->topic.empty()) return fail("give the topic to export with --topic (or --format foxglove)");
      auto r = bagtools::exportTopic(ex->file, absoluteName(ex->topic), ex->out);
      if (!r) return fail(r.status().message());
      std::printf("exported %llu messages to %s", static_cast<unsigned long long>(r->messages),
                  r->jsonlPath.c_str());
      if (r->images) std::printf(", %llu PNG images", static_cast<unsigned long long>(r->images));
      std::printf("\n");
      return 0;
    };
  });

  auto vf = std::make_shared<std::string>();
  auto* vc = bagc->add_subcommand(
      "verify",
      "Check every record, CRC and message of a bag (decoded with its schema) and its summary "
      "against its data; exits 1 on any problem");
  vc->add_option("FILE", *vf, "MCAP file")->required();
  vc->callback([&run, vf] {
    run = [vf] {
      auto r = bagtools::verifyBag(*vf);
      if (!r) return fail(r.status().message());
      std::fputs(r->text.c_str(), stdout);
      return r->problems.empty() ? 0 : 1;
    };
  });

  struct Recover {
    std::string in, out;
  };
  auto rv = std::make_shared<Recover>();
  auto* rc =
      bagc->add_subcommand("recover", "Rebuild a bag whose recorder died into a complete file");
  rc->add_option("IN", rv->in, "Damaged MCAP file")->required();
  rc->add_option("OUT", rv->out, "Rebuilt file")->required();
  rc->callback([&run, rv] {
    run = [rv] {
      auto r = bagtools::recoverBag(rv->in, rv->out);
      if (!r) return fail(str("cannot recover ", rv->in, ": ", r.status().message()));
      std::fputs(r->c_str(), stdout);
      return 0;
    };
  });

  auto pl = std::make_shared<PlayArgs>();
  auto* p = bagc->add_subcommand("play", "Publish the messages of a bag into the graph");
  p->add_option("FILE", pl->file, "MCAP file")->required();
  p->add_option("-r,--rate", pl->rate, "Speed factor (0: as fast as possible)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  p->add_option("--topics", pl->topics, "Only these topics");
  p->add_option("--start", pl->start, "Start this many seconds into the bag")
      ->check(CLI::NonNegativeNumber);
  p->add_option("--duration", pl->duration, "Play this many seconds (0: to the end)")
      ->check(CLI::NonNegativeNumber);
  p->add_flag("-l,--loop", pl->loop, "Start again at the end (until Ctrl-C)");
  p->add_flag("--clock", pl->clock, "Publish the log time as modelcap.msgs.Clock on /clock");
  p->add_option("--remap", pl->remaps, "Publish topic FROM as TO: FROM:=TO (repeatable)");
  p->add_option("--wait-subscribers", pl->waitSubscribers,
                "Seconds to wait for a subscriber on each topic before playing")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  p->add_flag("--lockstep", pl->lockstep,
              "Deterministic: wait for every subscriber, publish /clock, and hand out the next "
              "message only when the graph has finished with the previous one");
  p->add_flag("--frame-sets", pl->frameSets,
              "With --lockstep: consecutive messages of one type with equal log times (a frame "
              "set's images) are one step, worked on at once (see bag replay --help)");
  p->add_option("--wait-nodes", pl->waitNodes,
                "With --lockstep: nodes that must be up and spinning before the first message");
  p->add_option("--step-timeout", pl->stepTimeout,
                "With --lockstep: seconds the graph may take for one message")
      ->capture_default_str();
  p->callback([&g, &run, pl] { run = [&g, pl] { return bagPlay(g, *pl); }; });
}

}  // namespace modelcap::cli
