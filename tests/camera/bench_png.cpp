// The map PNG writer against OpenCV's encoder on a 640x480 silhouette mask and part labels.
#include <benchmark/benchmark.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_support.hpp"
#include "modelcap/camera/png.hpp"

namespace modelcap {
namespace {

cv::Mat map(bool labels) {
  cv::Mat m(480, 640, CV_8U, cv::Scalar(0));
  cv::ellipse(m, {320, 240}, {80, 200}, 10, 0, 360, cv::Scalar(labels ? 1 : 255), cv::FILLED);
  if (labels)
    for (int part = 2; part <= 7; ++part)
      cv::rectangle(m, cv::Rect(200 + 20 * part, 60 * part, 50, 40), cv::Scalar(part), cv::FILLED);
  return m;
}

void BM_MapPng(benchmark::State& state, bool labels) {
  const cv::Mat m = map(labels);
  for (auto _ : state) benchmark::DoNotOptimize(encodeMapPng(m, 1));
}

void BM_OpenCvPng(benchmark::State& state, bool labels) {
  const cv::Mat m = map(labels);
  std::vector<uchar> out;
  for (auto _ : state) {
    cv::imencode(".png", m, out, {cv::IMWRITE_PNG_COMPRESSION, 1});
    benchmark::DoNotOptimize(out.data());
  }
}

BENCHMARK_CAPTURE(BM_MapPng, mask, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_OpenCvPng, mask, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_MapPng, labels, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_OpenCvPng, labels, true)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace modelcap

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  addRatio({"map PNG vs cv::imencode, 640x480 mask", "BM_MapPng/mask", "BM_OpenCvPng/mask",
            "real_time", false, 0.5});
  addRatio({"map PNG vs cv::imencode, 640x480 labels", "BM_MapPng/labels", "BM_OpenCvPng/labels",
            "real_time", false, 0.5});
  return modelcap::bench::runAndReport(argc, argv, "PNG of masks and labels, one thread");
}
