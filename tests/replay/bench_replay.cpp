// Bag play and lock-step: play throughput of a 4-camera 640x480 30 fps bag (target: >= 10x
// real time) beside reading the same bag without publishing, and the lock-step cost per
// message beside a plain reliable publish that waits for its subscriber.
#include <benchmark/benchmark.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <future>
#include <thread>

#include "bench_support.hpp"
#include "image.pb.h"
#include "header.pb.h"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/lockstep.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node.hpp"

namespace modelcap {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kFrames = 60;  // 2 s at 30 fps, 4 views: 240 images of 921 600 bytes

const std::string& masterAddr() {
  static MasterThread master;  // lives for the whole benchmark run
  return master.address();
}

NodeOptions opts(const std::string& name) {
  NodeOptions o;
  o.name = name;
  o.masterAddress = masterAddr();
  o.handleSignals = false;
  o.quiet = true;
  o.publishLog = false;
  return o;
}

const std::string& cameraBag() {
  static std::string path = [] {
    std::string p = str("/tmp/modelcap-bench-cameras-", getpid(), ".mcap");
    bag::WriterOptions wo;
    wo.compression = bag::Compression::kNone;
    auto w = bag::McapWriter::open(p, wo);
    const auto& t = typeInfoOf<msgs::Image>();
    std::vector<uint16_t> ch;
    for (const char* v : {"front", "left", "back", "right"})
      ch.push_back(*(*w)->addProtobufTopic(str("/camera/", v, "/image"), t.name, t.descriptorSet));
    msgs::Image img;
    img.set_width(640);
    img.set_height(480);
    img.set_encoding("bgr8");
    img.set_step(640 * 3);
    img.set_data(std::string(640 * 480 * 3, '\x40'));
    for (int f = 0; f < kFrames; ++f) {
      uint64_t t = 1000000000ull + static_cast<uint64_t>(f) * 33333333ull;
      img.mutable_header()->set_stamp_ns(static_cast<int64_t>(t));
      for (size_t v = 0; v < ch.size(); ++v)
        (void)(*w)->write(ch[v], static_cast<uint32_t>(f + 1), t, t, img.SerializeAsString());
    }
    (void)(*w)->close();
    return p;
  }();
  return path;
}

void readOnly(benchmark::State& state) {
  const std::string& path = cameraBag();
  for (auto _ : state) {
    auto t0 = Clock::now();
    auto r = bag::McapReader::open(path);
    auto c = (*r)->messages();
    bag::MessageView v;
    size_t n = 0;
    while (*(*c)->next(v)) ++n;
    double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(secs);
    state.counters["x_realtime"] = (kFrames / 30.0) / secs;
    benchmark::DoNotOptimize(n);
  }
}

void playFast(benchmark::State& state) {
  const std::string& path = cameraBag();
  for (auto _ : state) {
    Node sub(opts("bench_cam_sub"));
    std::atomic<int> got{0};
    std::vector<Subscription> subs;
    for (const char* v : {"front", "left", "back", "right"})
      subs.push_back(*sub.subscribeRaw(str("/camera/", v, "/image"), [&](const RawMessage&) { ++got; }));
    std::atomic<bool> stop{false};
    std::thread rx([&] { sub.spinUntil([&] { return stop.load() || got.load() >= kFrames * 4; }, 120000); });
    Node player(opts("bench_player"));
    bagtools::RatePacing pacing(0);
    bagtools::PlayOptions po;
    po.path = path;
    po.waitSubscribersMs = 10000;
    auto t0 = Clock::now();
    auto r = bagtools::playBag(player, po, pacing);
    rx.join();
    double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    state.SetIterationTime(secs);
    state.counters["x_realtime"] = (kFrames / 30.0) / secs;
    if (!r || got.load() != kFrames * 4) state.SkipWithError("play lost messages");
  }
}

// One message through one subscriber that answers: plain (publish, wait for the echo) and
// lock-step (step: publish tagged, wait for the acknowledgement).
void roundTrip(benchmark::State& state, bool lockstep) {
  static int serial = 0;
  const std::string topic = str("/bench/step", serial++);
  const int n = 2000;
  for (auto _ : state) {
    std::atomic<bool> stop{false};
    std::atomic<int> handled{0};
    NodeOptions so = opts("bench_step_sub");
    so.useSimTime = lockstep;  // advertises /lockstep/ack at start
    Node subNode(so);
    auto echoPub = subNode.advertise<msgs::Header>(topic + "/echo");
    auto sub = subNode.subscribe<msgs::Header>(topic, [&](const msgs::Header& h, const MessageInfo&) {
      ++handled;
      if (!lockstep) (void)echoPub->publish(h);
    });
    std::thread t([&] { subNode.spinUntil([&] { return stop.load(); }, 120000); });
    Node player(opts("bench_step_player"));
    auto pub = player.advertiseRaw(topic, typeInfoOf<msgs::Header>());
    int echoes = 0;
    auto echoSub = player.subscribe<msgs::Header>(topic + "/echo", [&](const msgs::Header&, const MessageInfo&) { ++echoes; });
    LockstepCoordinator coord(player);
    (void)coord.waitForGraph({topic}, {}, 20000);
    msgs::Header h;
    auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) {
      if (lockstep) {
        (void)coord.step(*pub, h, 20000);
      } else {
        int want = echoes + 1;
        (void)pub->publish(h);
        player.spinUntil([&] { return echoes >= want; }, 20000);
      }
    }
    double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    stop = true;
    t.join();
    state.SetIterationTime(secs);
    state.counters["us_per_message"] = secs / n * 1e6;
  }
}

}  // namespace
}  // namespace modelcap

int main(int argc, char** argv) {
  using namespace modelcap;
  benchmark::RegisterBenchmark("play/read_only_4x640x480", readOnly)->UseManualTime()->Iterations(1)->Repetitions(3)->ReportAggregatesOnly(true);
  benchmark::RegisterBenchmark("play/publish_4x640x480", playFast)->UseManualTime()->Iterations(1)->Repetitions(3)->ReportAggregatesOnly(true);
  benchmark::RegisterBenchmark("step/plain_round_trip", roundTrip, false)->UseManualTime()->Iterations(1)->Repetitions(3)->ReportAggregatesOnly(true);
  benchmark::RegisterBenchmark("step/lockstep", roundTrip, true)->UseManualTime()->Iterations(1)->Repetitions(3)->ReportAggregatesOnly(true);
  bench::addRatio({"play speed vs read-only (x realtime)", "play/publish_4x640x480", "play/read_only_4x640x480", "x_realtime", true, 0.0});
  bench::addRatio({"lock-step vs plain round trip (us)", "step/lockstep", "step/plain_round_trip", "us_per_message", false, 0.0});
  int rc = bench::runAndReport(argc, argv, "bag play and lock-step");
  std::printf("targets: play >= 10x real time (x_realtime column of play/publish); lock-step overhead = "
              "difference of the two us_per_message rows\n");
  std::remove(cameraBag().c_str());
  return rc;
}
