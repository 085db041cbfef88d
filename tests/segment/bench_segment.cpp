// Segmenter cost per frame on one thread, beside OpenCV's BGR->HSV + inRange (the simplest
// possible chroma key) on the same frame in the same run. Target: <= 2x that baseline.
#include <benchmark/benchmark.h>

#include <map>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_support.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "segment_test_util.hpp"

namespace {

using namespace modelcap;

// The studio preset's screen, or the harsh one's (whose noise makes the segmenter classify a
// 3x3 mean of the image).
const cv::Mat& frame(int w, int h, bool harsh = false) {
  static std::map<std::pair<int, bool>, cv::Mat> frames;
  auto it = frames.find({w, harsh});
  if (it != frames.end()) return it->second;
  RigOptions rig;
  rig.width = w;
  rig.height = h;
  RenderOptions ro;
  ro.realism = harsh ? RealismOptions::harsh(1) : RealismOptions::studio(1);
  auto out = renderView(segtest::blockPerson(), orthogonal4(rig)[0], ro);
  MC_CHECK(out.isOk(), "render");
  return frames.emplace(std::make_pair(w, harsh), out->colour).first->second;
}

void BM_Segmenter(benchmark::State& state, int w, int h, bool harsh = false) {
  cv::setNumThreads(1);
  const cv::Mat& img = frame(w, h, harsh);
  Segmenter s;
  Segmentation seg;
  for (auto _ : state) {
    s.segment(img, &seg);
    benchmark::DoNotOptimize(seg.area);
  }
  if (!seg.hasPerson()) state.SkipWithError(seg.reason.c_str());
  state.counters["frames_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_HsvInRange(benchmark::State& state, int w, int h) {
  cv::setNumThreads(1);
  const cv::Mat& img = frame(w, h);
  cv::Mat hsv, mask;
  for (auto _ : state) {
    cv::cvtColor(img, hsv, cv::COLOR_BGR2HSV);
    cv::inRange(hsv, cv::Scalar(100, 80, 40), cv::Scalar(130, 255, 255), mask);
    benchmark::DoNotOptimize(mask.data);
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK_CAPTURE(BM_Segmenter, 640x480, 640, 480)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_HsvInRange, 640x480, 640, 480)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Segmenter, 640x480_harsh, 640, 480, true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Segmenter, 1920x1080, 1920, 1080)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_HsvInRange, 1920x1080, 1920, 1080)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  addRatio({"segmenter 640x480 vs HSV+inRange", "BM_Segmenter/640x480", "BM_HsvInRange/640x480",
            "real_time", false, 2.0});
  // The harsh screen's noise costs the rim refinement more passes: shown, no target (the
  // issue's is for a working studio).
  addRatio({"segmenter 640x480 harsh vs HSV+inRange", "BM_Segmenter/640x480_harsh",
            "BM_HsvInRange/640x480", "real_time", false});
  addRatio({"segmenter 1920x1080 vs HSV+inRange", "BM_Segmenter/1920x1080",
            "BM_HsvInRange/1920x1080", "real_time", false, 2.0});
  return modelcap::bench::runAndReport(argc, argv, "segmenter, one thread");
}
