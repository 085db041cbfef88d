// The segmenter on the generic human mesh (common/body) in the four orthogonal views.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/body/generic_model.hpp"
#include "modelcap/segment/chain.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "segment_test_util.hpp"

namespace modelcap {
namespace {

using namespace segtest;

// The generic model as a render mesh, each H-Anim segment in one of a few clothing / skin
// colours (none of them blue).
const RenderMesh& humanMesh() {
  static const RenderMesh mesh = [] {
    const TriMesh& t = genericModel().mesh;
    RenderMesh m;
    m.positions.reserve(t.positions.size());
    for (const auto& p : t.positions) m.positions.push_back(p.cast<float>());
    m.triangles = t.triangles;
    const cv::Vec3b palette[] = {{140, 170, 220}, {50, 60, 170},   {70, 80, 95},
                                 {60, 140, 90},   {150, 150, 150}, {40, 100, 200}};
    m.vertexColours.reserve(t.positions.size());
    for (size_t i = 0; i < t.positions.size(); ++i) {
      const int s = i < t.segment.size() ? t.segment[i] : 0;
      m.vertexColours.push_back(palette[static_cast<size_t>(std::max(0, s)) % 6]);
    }
    return m;
  }();
  return mesh;
}

class HumanViews : public ::testing::TestWithParam<std::tuple<std::string, int>> {};

TEST_P(HumanViews, MatchesTruth) {
  const auto& [preset, view] = GetParam();
  const Camera cam = orthogonal4()[static_cast<size_t>(view)];
  RenderOptions ro;
  ro.realism = *RealismOptions::preset(preset, 100 + static_cast<uint64_t>(view));
  auto r = renderView(humanMesh(), cam, ro);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  Segmenter s;
  Segmentation seg;
  s.segment(r->colour, &seg);
  ASSERT_EQ(seg.status, SegmentStatus::kOk) << seg.reason;
  const double v = maskIou(seg.mask, r->mask);
  const BoundaryError be = boundaryError(seg.mask, r->mask);
  std::printf("[segment] human %-6s %-6s IoU %.4f  boundary mean %.3f px max %.2f px  %s\n",
              cam.name.c_str(), preset.c_str(), v, be.mean, be.max, seg.reason.c_str());
  EXPECT_GE(v, preset == "clean" ? 0.99 : 0.98);
  EXPECT_EQ(seg.flags, 0u) << seg.reason;
  EXPECT_TRUE(isClosed8Connected(seg.chain));
  auto back = decodeChain(seg.chain.front(), seg.chainCode);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, seg.chain);
  // Every chain point is a mask pixel on the rim.
  const cv::Mat rim = maskBoundary(seg.mask);
  for (const cv::Point& p : seg.chain) ASSERT_EQ(rim.at<uint8_t>(p), 255);
  EXPECT_EQ(seg.area, cv::countNonZero(seg.mask));
  const std::string name = "human_" + cam.name + "_" + preset;
  const cv::Mat ov = overlay(r->colour, seg.mask, r->mask, seg.chain);
  cv::imwrite(outDir() + "/" + name + ".png", ov);
  cv::imwrite(outDir() + "/" + name + "_zoom.png", zoomed(ov, seg.bbox, 2));
}

INSTANTIATE_TEST_SUITE_P(Views, HumanViews,
                         ::testing::Combine(::testing::Values("clean", "studio", "harsh"),
                                            ::testing::Values(0, 1, 2, 3)),
                         [](const auto& info) {
                           return std::get<0>(info.param) + "_" +
                                  std::to_string(std::get<1>(info.param));
                         });

}  // namespace
}  // namespace modelcap
