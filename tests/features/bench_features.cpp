// Feature-detector cost per 640x480 view on one thread (target: <= 1 ms), beside OpenCV's
// border following of the same mask (cv::findContours, the least any chain-based detector
// does) in the same run.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_support.hpp"
#include "modelcap/features/features.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "modelcap/studio/studio.hpp"

namespace {

using namespace modelcap;

struct Views {
  std::unique_ptr<Studio> studio;
  std::vector<Segmentation> segs;
  std::vector<ViewSilhouette> views;
};

const Views& views() {
  static Views v = [] {
    Views out;
    StudioOptions o;
    o.subjectSeed = 2;
    auto st = Studio::create(o);
    MC_CHECK(st.isOk(), st.status().toString());
    out.studio = std::move(*st);
    StudioFrame f;
    MC_CHECK(out.studio->frame(0, &f).isOk(), "frame");
    out.segs.resize(f.views.size());
    for (size_t i = 0; i < f.views.size(); ++i) {
      Segmenter().segment(f.views[i].render.colour, &out.segs[i]);
      const Camera& cam = out.studio->cameras()[i];
      ViewSilhouette s;
      s.view = cam.name;
      s.role = viewRoleOf(cam);
      s.camera = &cam;
      s.mask = out.segs[i].mask;
      s.chain = out.segs[i].chain;
      s.image = f.views[i].render.colour;  // side views refine the near arm's outline in it
      out.views.push_back(s);
    }
    return out;
  }();
  return v;
}

void BM_FeaturesFrontView(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& v = views();
  FeatureDetector d;
  ViewFeatures f;
  for (auto _ : state) {
    d.detectView(v.views[0], &f);
    benchmark::DoNotOptimize(f.partArea[1]);
  }
  if (f.status != FeatureStatus::kOk) state.SkipWithError(f.reason.c_str());
}

// All four views of a frame set (side views aligned with the front): time per frame set.
void BM_FeaturesFrameSet(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& v = views();
  FeatureDetector d;
  std::vector<ViewFeatures> f;
  for (auto _ : state) {
    d.detect(v.views, &f);
    benchmark::DoNotOptimize(f.data());
  }
  state.counters["views"] = static_cast<double>(v.views.size());
}

void BM_FindContours(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& v = views();
  std::vector<std::vector<cv::Point>> contours;
  for (auto _ : state) {
    cv::findContours(v.views[0].mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    benchmark::DoNotOptimize(contours.data());
  }
}

BENCHMARK(BM_FeaturesFrontView)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FeaturesFrameSet)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FindContours)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  addRatio({"features, front view 640x480 vs findContours", "BM_FeaturesFrontView",
            "BM_FindContours", "real_time", false, 0.0, 0.0, ""});
  addRatio({"features, 4-view frame set vs findContours", "BM_FeaturesFrameSet",
            "BM_FindContours", "real_time", false, 0.0, 0.0, ""});
  return modelcap::bench::runAndReport(argc, argv, "feature detector (target <= 1 ms per view)");
}
