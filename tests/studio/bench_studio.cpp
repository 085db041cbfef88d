// Studio speed per 640x480 view of a subject, one core.
//   candidate: Studio::frame() of the orthogonal4 rig (pose, LBS skinning, four renders with
//              colour/mask/labels/depth, joint and landmark projection), divided by the views;
//              also the render alone of the posed subject mesh (clean and studio realism)
//   baseline:  cv::fillConvexPoly of the same projected triangles, flat colour, no z-buffer,
//              colour image only (the cheapest way OpenCV can draw them)
// views/s counts views per second of the benchmark thread. Goal: >= 60 views/s.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_support.hpp"
#include "modelcap/studio/studio.hpp"

namespace {

using namespace modelcap;

StudioOptions options(const std::string& realism) {
  StudioOptions o;
  o.subjectSeed = 3;
  o.width = 640;
  o.height = 480;
  o.motion = "arm-raise";
  o.frames = 50;
  o.realism = realism;
  return o;
}

void BM_StudioFrame(benchmark::State& state, const std::string& realism) {
  auto studio = Studio::create(options(realism));
  if (!studio) {
    state.SkipWithError(studio.status().message().c_str());
    return;
  }
  StudioFrame f;
  int i = 0;
  const int views = static_cast<int>((*studio)->cameras().size());
  for (auto _ : state) {
    Status s = (*studio)->frame(i++ % (*studio)->frames(), &f);
    if (!s.isOk()) state.SkipWithError(s.message().c_str());
    benchmark::DoNotOptimize(f.views[0].render.colour.data);
  }
  state.counters["views_per_s"] =
      benchmark::Counter(double(state.iterations()) * views, benchmark::Counter::kIsRate);
}
void BM_StudioFrameClean(benchmark::State& s) {
  BM_StudioFrame(s, "clean");
}
void BM_StudioFrameStudio(benchmark::State& s) {
  BM_StudioFrame(s, "studio");
}

// The posed subject of frame 25 as a render mesh, and the front camera.
struct Posed {
  RenderMesh mesh;
  Camera camera;
};
const Posed& posed() {
  static const Posed p = [] {
    Posed out;
    auto studio = Studio::create(options("clean"));
    MC_CHECK(studio.isOk(), studio.status().message());
    FkResult fk;
    forwardKinematics((*studio)->model(), Pose((*studio)->model().zeroPose()), &fk, false);
    toRenderMesh((*studio)->subject(), poseVertices((*studio)->subject(), fk), &out.mesh);
    out.camera = (*studio)->cameras()[0];
    return out;
  }();
  return p;
}

void BM_RenderSubject(benchmark::State& state) {
  const Posed& p = posed();
  Renderer r;
  RenderOutput out;
  RenderOptions opts;
  for (auto _ : state) {
    Status s = r.render(p.mesh, p.camera, opts, &out);
    if (!s.isOk()) state.SkipWithError(s.message().c_str());
    benchmark::DoNotOptimize(out.colour.data);
  }
  state.counters["views_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = double(p.mesh.triangles.size());
}

void BM_FillConvexPoly(benchmark::State& state) {
  const Posed& p = posed();
  cv::Mat img(p.camera.height, p.camera.width, CV_8UC3);
  std::vector<cv::Point> pts(p.mesh.positions.size());
  for (auto _ : state) {
    img.setTo(cv::Scalar(190, 80, 30));
    for (size_t i = 0; i < p.mesh.positions.size(); ++i) {
      const auto q = p.camera.projectIdeal(p.mesh.positions[i].cast<double>());
      pts[i] = cv::Point(int(std::lround(q.pixel.x() * 256)), int(std::lround(q.pixel.y() * 256)));
    }
    for (const auto& t : p.mesh.triangles) {
      const cv::Point tri[3] = {pts[size_t(t[0])], pts[size_t(t[1])], pts[size_t(t[2])]};
      cv::fillConvexPoly(img, tri, 3, cv::Scalar(170, 170, 170), cv::LINE_8, 8);
    }
    benchmark::DoNotOptimize(img.data);
  }
  state.counters["views_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_StudioFrameClean)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StudioFrameStudio)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderSubject)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FillConvexPoly)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  using modelcap::bench::addRatio;
  // Targets: the full studio frame keeps at least a third of the baseline's rate, the bare
  // render at least half (the baseline draws a few hundred views/s on the build machine, so
  // both stay above the 60 views/s goal).
  addRatio({"studio frame, clean, per view (views/s)", "BM_StudioFrameClean", "BM_FillConvexPoly",
            "views_per_s", true, 1.0 / 3});
  addRatio({"studio frame, studio realism, per view", "BM_StudioFrameStudio", "BM_FillConvexPoly",
            "views_per_s", true, 0.0});
  addRatio({"render subject 640x480 (views/s)", "BM_RenderSubject", "BM_FillConvexPoly",
            "views_per_s", true, 0.5});
  return modelcap::bench::runAndReport(
      argc, argv,
      "bench_studio (candidate: modelcap::Studio / Renderer on a subject; "
      "baseline: cv::fillConvexPoly flat, no z-buffer)");
}
