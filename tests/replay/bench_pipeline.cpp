// The segment pipeline (segmenter -> feature-detector, as real processes from
// launch/segment_nodes.yaml) on the bundled arm-raise bag: 100 frame sets of 4 views at
// 640x480, 3.96 s.
// - Lock-step replay (each message a step, and --frame-sets: a frame set's images one step),
//   against the bag's real time (target >= 2x).
// - Live: the bag played at 1x, 2x and 3x its 25 fps: frame sets per second through the
//   graph, shown only when the outputs equal the lock-step ones (the graph kept up).
// Each figure is the play phase; the start-up (processes, wiring) is shown beside it.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "bench_support.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/replay/replay.hpp"

namespace modelcap {
namespace {

const std::string kBag = std::string(MODELCAP_SOURCE_DIR) + "/bags/studio_arm_raise.mcap";
const char* kViews[] = {"front", "left", "back", "right"};

double bagSeconds() {
  static double s = [] {
    auto r = bag::McapReader::open(kBag);
    if (!r) return 0.0;
    const auto info = (*r)->info();
    return static_cast<double>(info.endNs - info.startNs) * 1e-9;
  }();
  return s;
}

replay::ReplayOptions segmentReplay() {
  replay::ReplayOptions o;
  o.launchFile = std::string(MODELCAP_SOURCE_DIR) + "/launch/segment_nodes.yaml";
  o.bag = kBag;
  for (const char* v : kViews) {
    o.playTopics.insert(str("/camera/", v, "/image"));
    o.playTopics.insert(str("/camera/", v, "/calibration"));
    o.recordTopics.push_back(str("/silhouette/", v));
    o.recordTopics.push_back(str("/features/", v));
  }
  o.out = str(std::filesystem::temp_directory_path().string(), "/modelcap-bench-pipeline-",
              getpid(), ".mcap");
  return o;
}

// The lock-step replay's outputs, every message a step: what live play must also give.
const std::string& reference() {
  static const std::string path = [] {
    replay::ReplayOptions o = segmentReplay();
    o.out += ".reference";
    auto r = replay::runReplay(o);
    return r ? o.out : std::string();
  }();
  return path;
}

void BM_SegmentPipeline(benchmark::State& state, bool live, bool frameSets, double rate = 1) {
  replay::ReplayOptions o = segmentReplay();
  o.live = live;
  o.liveRate = rate;
  o.liveExpect = 800;  // 100 frame sets x 4 views x (silhouette, features)
  o.stepTimeoutMs = 30000;
  o.groupFrameSets = frameSets;
  double startup = 0, play = 0;
  for (auto _ : state) {
    auto r = replay::runReplay(o);
    if (!r) {
      state.SkipWithError(r.status().message().c_str());
      return;
    }
    if (r->recorded != o.liveExpect) {
      const std::string& out = r->nodeOutput;
      state.SkipWithError(str("recorded ", r->recorded, " of ", o.liveExpect, "; the nodes said:\n",
                              out.substr(out.size() > 3000 ? out.size() - 3000 : 0))
                              .c_str());
      return;
    }
    if (live) {
      // Live must not cost correctness: the same outputs as the lock-step replay (every set
      // complete, nothing dropped), log times aside.
      replay::DiffOptions d;
      d.compareTimes = false;
      auto diff = replay::diffBags(reference(), o.out, d);
      if (!diff || *diff) {
        state.SkipWithError(str("live outputs differ from the lock-step replay's: ",
                                diff ? **diff : diff.status().message())
                                .c_str());
        return;
      }
    }
    state.SetIterationTime(r->playS);
    startup += r->startupS;
    play += r->playS;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["startup_s"] = startup / n;
  state.counters["x_realtime"] = bagSeconds() / (play / n);
  state.counters["frame_sets_per_s"] = 100.0 / (play / n);
  state.counters["realtime_1x"] = 1.0;
  state.counters["camera_25fps"] = 25.0;
  std::filesystem::remove(o.out);
}

BENCHMARK_CAPTURE(BM_SegmentPipeline, lockstep, false, false)
    ->UseManualTime()
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SegmentPipeline, lockstep_frame_sets, false, true)
    ->UseManualTime()
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SegmentPipeline, live_25fps, true, false, 1.0)
    ->UseManualTime()
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SegmentPipeline, live_50fps, true, false, 2.0)
    ->UseManualTime()
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SegmentPipeline, live_75fps, true, false, 3.0)
    ->UseManualTime()
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace modelcap

int main(int argc, char** argv) {
  // The launch finds the nodes beside its executable or on PATH: put the build's first.
  const char* path = std::getenv("PATH");
  setenv("PATH", (std::string(MODELCAP_BIN_DIR) + ":" + (path ? path : "")).c_str(), 1);
  using modelcap::bench::addRatio;
  modelcap::bench::Ratio r;
  r = {"lock-step replay vs the bag's real time",
       "BM_SegmentPipeline/lockstep",
       "BM_SegmentPipeline/lockstep",
       "x_realtime",
       true,
       2.0};
  r.baselineMetric = "realtime_1x";
  addRatio(r);
  r = {"lock-step --frame-sets vs real time",
       "BM_SegmentPipeline/lockstep_frame_sets",
       "BM_SegmentPipeline/lockstep_frame_sets",
       "x_realtime",
       true,
       2.0};
  r.baselineMetric = "realtime_1x";
  addRatio(r);
  // Live at 25, 50 and 75 frame sets/s: each row is there (not n/a) only when the outputs
  // equal the lock-step ones, i.e. the graph kept up at that rate.
  for (const char* fps : {"25", "50", "75"}) {
    const std::string name = modelcap::str("BM_SegmentPipeline/live_", fps, "fps");
    r = {modelcap::str("live at ", fps, " fps: frame sets/s vs 25"),
         name,
         name,
         "frame_sets_per_s",
         true,
         std::string(fps) == "25" ? 0.98 : 1.0};
    r.baselineMetric = "camera_25fps";
    addRatio(r);
  }
  return modelcap::bench::runAndReport(argc, argv,
                                       "segment pipeline on studio_arm_raise.mcap, play phase");
}
