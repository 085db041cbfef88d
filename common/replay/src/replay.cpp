#include <atomic>
#include <chrono>
#include <cstdlib>
#include <future>
#include <sstream>
#include <thread>

#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/lockstep.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/launch/launch_file.hpp"
#include "modelcap/launch/supervisor.hpp"
#include "modelcap/replay/replay.hpp"

namespace modelcap::replay {

Result<ReplayResult> runReplay(const ReplayOptions& o) {
  ReplayResult result;
  using Clock = std::chrono::steady_clock;
  const auto started = Clock::now();
  auto secondsSince = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  // Every node this process starts runs on sim time.
  setenv("MODELCAP_USE_SIM_TIME", "1", 1);
  MasterThread master;  // private to this replay, on an ephemeral port
  if (master.address().empty()) return master.status();
  const std::string address = master.address();

  LoadOptions load;
  load.getEnv = [&](const std::string& name) -> std::optional<std::string> {
    if (name == "MODELCAP_MASTER") return address;
    const char* v = std::getenv(name.c_str());
    return v ? std::optional<std::string>(v) : std::nullopt;
  };
  auto plan = loadLaunchFile(o.launchFile, o.launchArgs, load);
  if (!plan) return plan.status();
  plan->master.address = address;
  std::vector<std::string> nodes;
  for (const auto& n : plan->nodes) nodes.push_back(n.name.empty() || n.name[0] == '/' ? n.name : "/" + n.name);

  // The recorder: its own node on its own thread, on sim time.
  std::atomic<bool> stopRecorder{false};
  std::promise<Status> recorderReady;
  auto recorderReadyF = recorderReady.get_future();
  Status recorderStatus;
  uint64_t recorded = 0;
  std::atomic<uint64_t> arrived{0};
  const std::string recorderName = "/_replay/recorder";
  std::thread recorderThread([&] {
    NodeOptions no;
    no.name = recorderName;
    no.masterAddress = address;
    no.useSimTime = true;
    no.handleSignals = false;
    no.quiet = true;
    no.publishLog = false;
    Node node(no);
    bagtools::RecordOptions ro;
    ro.path = o.out;
    ro.compression = bag::Compression::kNone;
    auto rec = bagtools::BagRecorder::open(ro);
    if (!rec) {
      recorderReady.set_value(rec.status());
      return;
    }
    std::vector<Subscription> subs;
    for (const auto& topic : o.recordTopics) {
      auto sub = node.subscribeRaw(topic, [&](const RawMessage& m) {
        Status s = (*rec)->write(bagtools::incomingFrom(m, node.now()));
        if (!s.isOk() && recorderStatus.isOk()) recorderStatus = s;
        ++arrived;
      });
      if (!sub) {
        recorderReady.set_value(sub.status());
        return;
      }
      subs.push_back(*sub);
    }
    recorderReady.set_value(Status::ok());
    node.spinUntil([&] { return stopRecorder.load(); }, 24 * 3600 * 1000);
    recorded = (*rec)->totalMessages();
    Status closed = (*rec)->close();
    if (!closed.isOk() && recorderStatus.isOk()) recorderStatus = closed;
  });
  auto joinRecorder = [&] {
    stopRecorder = true;
    if (recorderThread.joinable()) recorderThread.join();
  };
  Status rs = recorderReadyF.get();
  if (!rs.isOk()) {
    joinRecorder();
    return rs;
  }
  nodes.push_back(recorderName);

  // The graph under test.
  std::atomic<bool> stopLaunch{false};
  std::ostringstream launchOut;
  int launchCode = 0;
  std::thread launchThread([&] {
    RunOptions run;
    run.handleSignals = false;
    run.stopRequested = &stopLaunch;
    run.masterReachable = [] { return true; };  // the private master is up
    run.out = &launchOut;
    run.err = &launchOut;
    run.shutdownTimeoutSec = 3.0;
    launchCode = runLaunch(*plan, run);
  });
  auto stopAll = [&] {
    stopLaunch = true;
    if (launchThread.joinable()) launchThread.join();
    joinRecorder();
    result.nodeOutput = launchOut.str();
  };

  Status played = [&]() -> Status {
    NodeOptions po;
    po.name = "/_replay/player";
    po.masterAddress = address;
    po.handleSignals = false;
    po.quiet = true;
    po.publishLog = false;
    Node player(po);
    LockstepCoordinator lockstep(player);
    bagtools::LockstepPacing lockstepPacing(lockstep, o.stepTimeoutMs);
    bagtools::RatePacing livePacing(o.liveRate);
    bagtools::PlayOptions play;
    play.path = o.bag;
    play.topics = o.playTopics;
    play.clock = true;
    Clock::time_point firstPlayed{};
    play.progress = [&](const bagtools::PlayProgress& p) {
      if (p.published == 1) firstPlayed = Clock::now();
    };
    if (o.live) {
      // Live: the graph must be wired before the first frame, as the lock-step player
      // ensures; then frames go out by their log times at liveRate (0: as fast as the
      // graph's back-pressure allows).
      Status wired = lockstep.waitForGraph({}, nodes, o.startTimeoutMs);
      if (!wired.isOk()) return wired;
      play.waitSubscribersMs = o.startTimeoutMs;
    } else {
      play.waitSubscribersMs = 0;
      lockstepPacing.expectNodes(nodes, o.startTimeoutMs);
      lockstepPacing.groupFrameSets(o.groupFrameSets);
    }
    bagtools::PacingStrategy& pacing =
        o.live ? static_cast<bagtools::PacingStrategy&>(livePacing) : lockstepPacing;
    auto r = bagtools::playBag(player, play, pacing);
    if (!r) return r.status();
    if (o.live) {
      // Until the outputs are in, or the graph has been quiet for a step's time.
      uint64_t seen = arrived.load();
      auto quietSince = Clock::now();
      while (arrived.load() < o.liveExpect) {
        player.spinOnce(10);
        if (arrived.load() != seen) {
          seen = arrived.load();
          quietSince = Clock::now();
        } else if (secondsSince(quietSince) * 1000 > o.stepTimeoutMs) {
          break;
        }
      }
    }
    result.played = r->published;
    result.acks = lockstep.stats().acks;
    if (r->published > 0) {
      result.startupS = std::chrono::duration<double>(firstPlayed - started).count();
      result.playS = secondsSince(firstPlayed);
    }
    return Status::ok();
  }();
  stopAll();
  if (!played.isOk()) {
    return Status(played.code(), str(played.message(), "\n--- node output ---\n", result.nodeOutput));
  }
  if (!recorderStatus.isOk()) return recorderStatus;
  if (launchCode != 0) {
    return internalError(str("the launch exited with ", launchCode, "\n--- node output ---\n",
                             result.nodeOutput));
  }
  result.recorded = recorded;
  return result;
}

}  // namespace modelcap::replay
