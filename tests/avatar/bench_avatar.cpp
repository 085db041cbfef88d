// Time to build one avatar from a 4-view 640x480 frame set on one core (target: <= 1 s
// without refinement), with and without refinement, beside the cost of rendering the generic
// model's four model images (the least the method does) in the same run. The generic model
// and its model images are made once, before timing: a node does that at start-up.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>

#include "bench_support.hpp"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/avatar/builder.hpp"
#include "modelcap/features/front_end.hpp"
#include "modelcap/studio/studio.hpp"

namespace {

using namespace modelcap;

struct Inputs {
  std::vector<Camera> cameras;
  std::vector<AvatarInputView> views;
};

const Inputs& inputs() {
  static Inputs in = [] {
    Inputs out;
    StudioOptions o;
    o.subjectSeed = 2;
    o.realism = "studio";
    auto st = Studio::create(o);
    MC_CHECK(st.isOk(), st.status().toString());
    StudioFrame f;
    MC_CHECK((*st)->frame(0, &f).isOk(), "frame");
    out.cameras = (*st)->cameras();
    std::vector<cv::Mat> images;
    for (const auto& v : f.views) images.push_back(v.render.colour);
    out.views = frontEndInputs(out.cameras, images);
    return out;
  }();
  return in;
}

void buildAvatar(benchmark::State& state, bool refine) {
  cv::setNumThreads(1);
  const Inputs& in = inputs();
  AvatarBuilderOptions o;
  o.refine = refine;
  AvatarBuilder builder(o);
  (void)builder.build(in.views);  // the model images, once
  Avatar a;
  for (auto _ : state) {
    a = builder.build(in.views);
    benchmark::DoNotOptimize(a.mesh.positions.data());
  }
  if (!a.built()) state.SkipWithError(a.reason.c_str());
}

void BM_AvatarBuild(benchmark::State& state) {
  buildAvatar(state, false);
}
void BM_AvatarBuildRefined(benchmark::State& state) {
  buildAvatar(state, true);
}

void BM_RenderModelImages(benchmark::State& state) {
  cv::setNumThreads(1);
  const Inputs& in = inputs();
  const RenderMesh mesh = toRenderMesh(genericModel().mesh);
  Renderer r;
  RenderOutput out;
  for (auto _ : state) {
    for (const auto& cam : in.cameras) {
      Status s = r.render(mesh, cam, RenderOptions{}, &out);
      benchmark::DoNotOptimize(s);
    }
  }
}

BENCHMARK(BM_AvatarBuild)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AvatarBuildRefined)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderModelImages)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  // The target is absolute (1 s): a ratio of ~0 plus 1000 ms of slack.
  addRatio({"avatar build vs 4 model renders (<= 1 s)", "BM_AvatarBuild", "BM_RenderModelImages",
            "real_time", false, 1e-9, 1000.0, "ms"});
  addRatio({"avatar build + refinement vs 4 model renders", "BM_AvatarBuildRefined",
            "BM_RenderModelImages", "real_time", false, 0.0, 0.0, ""});
  return modelcap::bench::runAndReport(
      argc, argv, "avatar builder (target <= 1 s per avatar without refinement)");
}
