// Export of a 20 000-triangle avatar with a 2048^2 atlas and 1000 motion frames, per format,
// on one core (target: <= 1 s each), beside encoding the atlas as PNG alone (what every
// textured format does at least once) in the same run.
#include <benchmark/benchmark.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bench_support.hpp"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/avatar/builder.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/features/front_end.hpp"
#include "modelcap/studio/studio.hpp"

namespace {

using namespace modelcap;

struct Data {
  Avatar avatar;
  std::unique_ptr<KinematicModel> model;
  MotionClip clip;
  JointAnimation anim;
};

const Data& data() {
  static Data d = [] {
    Data out;
    StudioOptions o;
    o.subjectSeed = 2;
    auto st = Studio::create(o);
    MC_CHECK(st.isOk(), st.status().toString());
    StudioFrame f;
    MC_CHECK((*st)->frame(0, &f).isOk(), "frame");
    std::vector<cv::Mat> images;
    for (const auto& v : f.views) images.push_back(v.render.colour);
    const std::vector<AvatarInputView> in = frontEndInputs((*st)->cameras(), images);
    AvatarBuilderOptions bo;
    bo.texture.size = 2048;
    bo.refine = false;
    out.avatar = AvatarBuilder(bo).build(in);
    MC_CHECK(out.avatar.built(), out.avatar.reason);
    out.model = std::make_unique<KinematicModel>(avatarModel(out.avatar));
    out.clip = *loadMotion(*out.model, "walk", 1000, 25.0);
    out.anim = sampleAnimation(*out.model, out.clip);
    return out;
  }();
  return d;
}

const std::string kDir = "/tmp";

void BM_ExportGlb(benchmark::State& state) {
  cv::setNumThreads(1);
  const Data& d = data();
  for (auto _ : state) {
    auto a = sampleAnimation(*d.model, d.clip);
    MC_CHECK(writeGlb(kDir + "/modelcap_bench.glb", d.avatar, &a).isOk(), "glb");
  }
}
void BM_ExportVrml(benchmark::State& state) {
  cv::setNumThreads(1);
  const Data& d = data();
  for (auto _ : state) {
    auto a = sampleAnimation(*d.model, d.clip);
    MC_CHECK(writeVrml(kDir + "/modelcap_bench.wrl", d.avatar, &a).isOk(), "wrl");
  }
}
void BM_ExportBvh(benchmark::State& state) {
  const Data& d = data();
  for (auto _ : state)
    MC_CHECK(writeAvatarBvh(kDir + "/modelcap_bench.bvh", *d.model, d.clip).isOk(), "bvh");
}
void BM_ExportObj(benchmark::State& state) {
  cv::setNumThreads(1);
  const Data& d = data();
  for (auto _ : state)
    MC_CHECK(writeAvatarObj(kDir + "/modelcap_bench.obj", d.avatar).isOk(), "obj");
}
void BM_EncodeAtlasPng(benchmark::State& state) {
  cv::setNumThreads(1);
  const Data& d = data();
  std::vector<uchar> png;
  for (auto _ : state) {
    cv::imencode(".png", d.avatar.texture, png);
    benchmark::DoNotOptimize(png.data());
  }
}

BENCHMARK(BM_ExportGlb)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ExportVrml)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ExportBvh)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ExportObj)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EncodeAtlasPng)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  // Targets are absolute (<= 1 s per format): a ratio of ~0 plus 1000 ms of slack.
  for (const char* f : {"Glb", "Vrml", "Bvh", "Obj"}) {
    addRatio({std::string("export ") + f + ", 20k triangles, 2048^2, 1000 frames (<= 1 s)",
              std::string("BM_Export") + f, "BM_EncodeAtlasPng", "real_time", false, 1e-9, 1000.0,
              "ms"});
  }
  return modelcap::bench::runAndReport(argc, argv, "exporters (target <= 1 s per format)");
}
