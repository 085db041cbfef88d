// The segmenter on the parametric subjects of common/body (textured clothing, hair, shoes).
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/body/subject.hpp"
#include "modelcap/segment/chain.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "segment_test_util.hpp"

namespace modelcap {
namespace {

using namespace segtest;

RenderMesh subjectMesh(const Subject& s) {
  const TriMesh t = splitUvSeams(s.body.mesh);
  RenderMesh m;
  for (const auto& p : t.positions) m.positions.push_back(p.cast<float>());
  m.triangles = t.triangles;
  for (const auto& uv : t.uvs) m.uvs.push_back(uv.cast<float>());
  m.textures.push_back(s.texture);
  return m;
}

const Subject& subject(uint64_t seed) {
  static std::map<uint64_t, Subject> cache;
  auto it = cache.find(seed);
  if (it == cache.end()) it = cache.emplace(seed, makeSubject(subjectParams(seed), {}, 512)).first;
  return it->second;
}

class Subjects : public ::testing::TestWithParam<std::tuple<uint64_t, std::string>> {};

TEST_P(Subjects, MatchTruth) {
  const auto& [seed, preset] = GetParam();
  const Subject& s = subject(seed);
  const RenderMesh mesh = subjectMesh(s);
  for (int view = 0; view < 4; view += 1) {
    const Camera cam = orthogonal4()[static_cast<size_t>(view)];
    RenderOptions ro;
    ro.realism = *RealismOptions::preset(preset, seed * 10 + static_cast<uint64_t>(view));
    auto r = renderView(mesh, cam, ro);
    ASSERT_TRUE(r.isOk()) << r.status().toString();
    Segmenter seg;
    Segmentation out;
    seg.segment(r->colour, &out);
    ASSERT_EQ(out.status, SegmentStatus::kOk) << out.reason;
    const double v = maskIou(out.mask, r->mask);
    const BoundaryError be = boundaryError(out.mask, r->mask);
    std::printf(
        "[segment] subject %llu %-6s %-6s IoU %.4f  boundary mean %.3f px max %.2f px  %s | %s\n",
        static_cast<unsigned long long>(seed), cam.name.c_str(), preset.c_str(), v, be.mean, be.max,
        out.reason.c_str(), s.describe().c_str());
    const std::string name = "subject" + std::to_string(seed) + "_" + cam.name + "_" + preset;
    const cv::Mat ov = overlay(r->colour, out.mask, r->mask, out.chain);
    cv::imwrite(outDir() + "/" + name + ".png", ov);
    cv::imwrite(outDir() + "/" + name + "_zoom.png", zoomed(ov, cv::boundingRect(r->mask), 2));
    // Harsh (strong noise, 50% spill, 60% contact shadow): dark shoes in the deep shadow
    // lose 1-3 px of rim; measured 0.966..0.990.
    EXPECT_GE(v, preset == "clean" ? 0.99 : (preset == "studio" ? 0.98 : 0.96)) << name;
    EXPECT_TRUE(isClosed8Connected(out.chain));
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, Subjects,
                         ::testing::Combine(::testing::Values(uint64_t{1}, uint64_t{2}, uint64_t{3},
                                                              uint64_t{4}),
                                            ::testing::Values("clean", "studio", "harsh")),
                         [](const auto& info) {
                           return "seed" + std::to_string(std::get<0>(info.param)) + "_" +
                                  std::get<1>(info.param);
                         });

}  // namespace
}  // namespace modelcap
