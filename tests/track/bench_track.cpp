// Frames per second of the tracker on one core: 4 views at 640x480, the walk of a held-out
// subject (612, studio realism) with the avatar built from its first frame set, frame after
// frame (the clip starts again from the capture pose at its end). Targets: >= 30 frame sets/s
// with the paper's 21 DOF, >= 10 with the full 41; the baseline, measured in the same run, is
// rendering the avatar once in the 4 views (the least one Gauss-Newton render step costs).
// Counters say where the time goes, in ms per frame set.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>

#include "bench_support.hpp"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/avatar/builder.hpp"
#include "modelcap/studio/studio.hpp"
#include "modelcap/track/tracker.hpp"

namespace {

using namespace modelcap;

struct Clip {
  Avatar avatar;
  std::vector<Camera> cameras;
  std::vector<std::vector<cv::Mat>> masks;  // [frame][view]
};

const Clip& clip() {
  static const Clip c = [] {
    Clip out;
    StudioOptions o;
    o.subjectSeed = 612;
    o.motion = "walk";
    o.frames = 100;
    o.leadIn = 10;
    o.realism = "studio";
    o.centre = true;
    auto st = Studio::create(o);
    MC_CHECK(st.isOk(), st.status().toString());
    out.cameras = (*st)->cameras();
    for (int f = 0; f < 40; ++f) {
      StudioFrame frame;
      MC_CHECK((*st)->frame(f, &frame).isOk(), "frame");
      std::vector<cv::Mat> m;
      for (const auto& v : frame.views) m.push_back(v.render.mask.clone());
      out.masks.push_back(std::move(m));
      if (f == 0) {
        std::vector<cv::Mat> images;
        for (const auto& v : frame.views) images.push_back(v.render.colour);
        AvatarBuilder builder;
        out.avatar = builder.build(frontEndInputs(out.cameras, images));
        MC_CHECK(out.avatar.built(), out.avatar.reason);
      }
    }
    return out;
  }();
  return c;
}

void track(benchmark::State& state, DofSet dofs) {
  cv::setNumThreads(1);
  const Clip& c = clip();
  TrackerOptions o;
  o.dofs = dofs;
  Tracker tracker(c.avatar, o);
  size_t f = 0;
  int lost = 0;
  for (auto _ : state) {
    if (f == c.masks.size()) {
      f = 0;
      tracker.reset();
    }
    std::vector<TrackerView> views;
    for (size_t v = 0; v < c.cameras.size(); ++v) views.push_back({c.cameras[v], c.masks[f][v]});
    const TrackResult r = tracker.track(views);
    lost += r.status == TrackStatus::kLost;
    benchmark::DoNotOptimize(r.pose.angles.data());
    ++f;
  }
  const TrackerTimings& t = tracker.timings();
  const double n = std::max(t.frameSets, 1);
  state.counters["frames_per_s"] = n / std::max(t.totalSeconds, 1e-12);
  state.counters["person_rim_ms"] = 1e3 * t.rimSeconds / n;
  state.counters["render_ms"] = 1e3 * t.renderSeconds / n;
  state.counters["model_rim_ms"] = 1e3 * t.modelRimSeconds / n;
  state.counters["lines_ms"] = 1e3 * t.linesSeconds / n;
  state.counters["rows_ms"] = 1e3 * t.rowsSeconds / n;
  state.counters["svd_ms"] = 1e3 * t.svdSeconds / n;
  state.counters["solves"] = t.solves / n;
  state.counters["renders"] = t.renders / n;
  if (lost) state.SkipWithError("frames were lost");
}

void BM_Track21(benchmark::State& state) {
  track(state, DofSet::kPaper21);
}
void BM_Track41(benchmark::State& state) {
  track(state, DofSet::kFull);
}

void BM_RenderAvatar4Views(benchmark::State& state) {
  cv::setNumThreads(1);
  const Clip& c = clip();
  const RenderMesh mesh = toRenderMesh(c.avatar.mesh);
  Renderer r;
  RenderOutput out;
  for (auto _ : state) {
    for (const auto& cam : c.cameras) {
      Status s = r.render(mesh, cam, RenderOptions{}, &out);
      benchmark::DoNotOptimize(s);
    }
  }
}

BENCHMARK(BM_Track21)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Track41)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_RenderAvatar4Views)->Unit(benchmark::kMillisecond);

void BM_RenderAvatar4ViewsGeometry(benchmark::State& state) {
  cv::setNumThreads(1);
  const Clip& c = clip();
  RenderMesh mesh = toRenderMesh(c.avatar.mesh);
  mesh.normals.clear();
  Renderer r;
  RenderOutput out;
  RenderOptions ro;
  ro.shade = false;
  for (auto _ : state) {
    for (const auto& cam : c.cameras) {
      Status s = r.render(mesh, cam, ro, &out);
      benchmark::DoNotOptimize(s);
    }
  }
}
BENCHMARK(BM_RenderAvatar4ViewsGeometry)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  // The targets are absolute (33.3 ms and 100 ms per frame set): a ratio of ~0 plus slack.
  addRatio({"track 21 DOF, 4 views vs 4 avatar renders (<= 33.3 ms: 30 fps)", "BM_Track21",
            "BM_RenderAvatar4Views", "real_time", false, 1e-9, 33.3, "ms"});
  addRatio({"track 41 DOF, 4 views vs 4 avatar renders (<= 100 ms: 10 fps)", "BM_Track41",
            "BM_RenderAvatar4Views", "real_time", false, 1e-9, 100.0, "ms"});
  return modelcap::bench::runAndReport(argc, argv,
                                       "tracker (targets: 30 fps with 21 DOF, 10 fps with 41)");
}
