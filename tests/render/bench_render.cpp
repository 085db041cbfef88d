// Render speed per 640x480 view of a 20 000-triangle closed mesh, one core.
//   candidate: modelcap::Renderer (z-buffer, clipping, perspective-correct shading, all four
//              output images), clean / textured / textured with the studio realism preset
// views/s counts views per CPU second of the benchmark thread.
//   baseline:  cv::fillConvexPoly of the same projected triangles, flat colour, no z-buffer,
//              no shading, colour image only (the cheapest way OpenCV can draw them)
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_support.hpp"
#include "modelcap/camera/rigs.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/render/shapes.hpp"

namespace {

using namespace modelcap;

// 19 800 triangles: a body-sized sphere filling about half the frame height.
const RenderMesh& benchMesh() {
  static const RenderMesh m = [] {
    RenderMesh s = makeUvSphere({0.0f, 0.95f, 0.0f}, 0.6f, 100, 100);
    return s;
  }();
  return m;
}

const RenderMesh& texturedMesh() {
  static const RenderMesh m = [] {
    RenderMesh s = benchMesh();
    s.textures = {makeChecker(16, 32, {40, 200, 240}, {30, 30, 160})};
    return s;
  }();
  return m;
}

void renderBench(benchmark::State& state, const RenderMesh& mesh, const RealismOptions& realism) {
  const Camera cam = orthogonal4()[0];
  Renderer r;
  RenderOutput out;
  RenderOptions opts;
  opts.realism = realism;
  for (auto _ : state) {
    Status st = r.render(mesh, cam, opts, &out);
    if (!st) state.SkipWithError(st.message().c_str());
    benchmark::DoNotOptimize(out.colour.data);
  }
  state.counters["views_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["triangles"] = double(mesh.triangles.size());
}

void BM_Render(benchmark::State& s) {
  renderBench(s, benchMesh(), RealismOptions::clean());
}
void BM_RenderTextured(benchmark::State& s) {
  renderBench(s, texturedMesh(), RealismOptions::clean());
}
void BM_RenderStudio(benchmark::State& s) {
  renderBench(s, texturedMesh(), RealismOptions::studio(1));
}

void BM_FillConvexPoly(benchmark::State& state) {
  const RenderMesh& mesh = benchMesh();
  const Camera cam = orthogonal4()[0];
  cv::Mat img(cam.height, cam.width, CV_8UC3);
  std::vector<cv::Point> pts(mesh.positions.size());
  for (auto _ : state) {
    img.setTo(cv::Scalar(190, 80, 30));
    for (size_t i = 0; i < mesh.positions.size(); ++i) {
      const auto p = cam.projectIdeal(mesh.positions[i].cast<double>());
      pts[i] = cv::Point(int(std::lround(p.pixel.x() * 256)), int(std::lround(p.pixel.y() * 256)));
    }
    for (const auto& t : mesh.triangles) {
      const cv::Point tri[3] = {pts[size_t(t[0])], pts[size_t(t[1])], pts[size_t(t[2])]};
      cv::fillConvexPoly(img, tri, 3, cv::Scalar(170, 170, 170), cv::LINE_8, 8);
    }
    benchmark::DoNotOptimize(img.data);
  }
  state.counters["views_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_Render)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderTextured)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderStudio)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FillConvexPoly)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // one core, for the baseline and the realism filters alike
  using modelcap::bench::addRatio;
  // Target: at least half the baseline's rate (the baseline draws ~300 views/s on the 2-core
  // build machine, so this also keeps the renderer above the 60 views/s goal).
  addRatio({"render 20k tris 640x480 (views/s)", "BM_Render", "BM_FillConvexPoly", "views_per_s",
            true, 0.5});
  addRatio({"render textured (views/s)", "BM_RenderTextured", "BM_FillConvexPoly", "views_per_s",
            true, 0.0});
  addRatio({"render textured+studio (views/s)", "BM_RenderStudio", "BM_FillConvexPoly",
            "views_per_s", true, 0.0});
  return modelcap::bench::runAndReport(argc, argv,
                                       "bench_render (candidate: modelcap::Renderer; baseline: "
                                       "cv::fillConvexPoly flat, no z-buffer)");
}
