#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "modelcap/segment/chain.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "segment_test_util.hpp"

namespace modelcap {
namespace {

using namespace segtest;

RenderOutput renderScene(const RenderMesh& mesh, const RealismOptions& realism,
                         const Camera& cam = frontCamera()) {
  RenderOptions ro;
  ro.realism = realism;
  auto out = renderView(mesh, cam, ro);
  MC_CHECK(out.isOk(), out.status().message().c_str());
  return std::move(*out);
}

cv::Point pixelOf(const Camera& cam, const Eigen::Vector3d& world) {
  const auto p = cam.project(world);
  return {static_cast<int>(std::lround(p.pixel.x())), static_cast<int>(std::lround(p.pixel.y()))};
}

// --- chain code -------------------------------------------------------------------------

TEST(Chain, EncodeDecodeRoundTrip) {
  const std::vector<cv::Point> sq = {{2, 2}, {3, 2}, {4, 3}, {3, 4}, {2, 4}, {1, 3}};
  auto code = encodeChain(sq);
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(code->size(), sq.size());
  EXPECT_EQ((*code)[0], 0);  // east
  EXPECT_EQ((*code)[1], 7);  // south-east (y down)
  auto back = decodeChain(sq[0], *code);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, sq);
  EXPECT_FALSE(encodeChain({{0, 0}, {2, 0}}).has_value());  // a jump
  EXPECT_FALSE(decodeChain({0, 0}, {0, 0}).has_value());    // does not close
  EXPECT_FALSE(decodeChain({0, 0}, {9}).has_value());
  auto one = encodeChain({{5, 5}});
  ASSERT_TRUE(one.has_value());
  EXPECT_TRUE(one->empty());
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ(chainDirection({0, 0}, {kChainDx[k], kChainDy[k]}), k);
  }
}

// --- chroma key on rendered scenes ------------------------------------------------------

SceneResult checkScene(const std::string& name, const RenderMesh& mesh,
                       const RealismOptions& realism, Segmentation* seg,
                       const SegmenterOptions& so = {}) {
  const RenderOutput r = renderScene(mesh, realism, frontCamera());
  const SceneResult res = segmentAndMeasure(name, r.colour, r.mask, so, seg);
  EXPECT_EQ(seg->status, SegmentStatus::kOk) << name << ": " << seg->reason;
  return res;
}

// The chain is closed, 8-connected, decodes from its code, and is exactly the set of mask
// pixels 4-adjacent to the background outside the person.
void checkChain(const Segmentation& seg) {
  ASSERT_FALSE(seg.chain.empty());
  EXPECT_TRUE(isClosed8Connected(seg.chain));
  auto back = decodeChain(seg.chain.front(), seg.chainCode);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, seg.chain);
  // Exterior background: 4-connected to the image frame (padded).
  cv::Mat padded;
  cv::copyMakeBorder(seg.mask, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat ext = padded.clone();
  cv::floodFill(ext, cv::Point(0, 0), cv::Scalar(128), nullptr, 0, 0, 4);
  std::set<std::pair<int, int>> expected, got;
  for (int y = 0; y < seg.mask.rows; ++y) {
    for (int x = 0; x < seg.mask.cols; ++x) {
      if (!seg.mask.at<uint8_t>(y, x)) continue;
      const int py = y + 1, px = x + 1;
      if (ext.at<uint8_t>(py - 1, px) == 128 || ext.at<uint8_t>(py + 1, px) == 128 ||
          ext.at<uint8_t>(py, px - 1) == 128 || ext.at<uint8_t>(py, px + 1) == 128) {
        expected.insert({x, y});
      }
    }
  }
  for (const cv::Point& p : seg.chain) {
    EXPECT_EQ(seg.mask.at<uint8_t>(p), 255);
    got.insert({p.x, p.y});
  }
  EXPECT_EQ(got, expected);
  EXPECT_EQ(seg.bbox, cv::boundingRect(seg.mask));
  EXPECT_EQ(seg.area, cv::countNonZero(seg.mask));
}

TEST(Segment, BlockPersonCleanIsExact) {
  Segmentation seg;
  const auto r = checkScene("person_clean", blockPerson(), RealismOptions::clean(), &seg);
  EXPECT_GE(r.iou, 0.99);
  EXPECT_LE(r.be.mean, 0.2);
  EXPECT_LE(r.be.max, 1.5);
  checkChain(seg);
  EXPECT_EQ(seg.flags, 0u) << seg.reason;
  EXPECT_NEAR(seg.keyColour[0], 190, 2);
  EXPECT_NEAR(seg.keyColour[1], 80, 2);
  EXPECT_NEAR(seg.keyColour[2], 30, 2);
  const Camera cam = frontCamera();
  // The open gap between the hanging arm and the torso, and the enclosed akimbo hole, stay
  // background.
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(cam, openGapPoint())), 0);
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(cam, enclosedHolePoint())), 0);
}

class Realism : public ::testing::TestWithParam<std::tuple<std::string, uint64_t>> {};

TEST_P(Realism, BlockPersonMatchesTruth) {
  const auto& [preset, seed] = GetParam();
  auto realism = RealismOptions::preset(preset, seed);
  ASSERT_TRUE(realism.isOk());
  Segmentation seg;
  const auto r =
      checkScene("person_" + preset + "_" + std::to_string(seed), blockPerson(), *realism, &seg);
  EXPECT_GE(r.iou, preset == "clean" ? 0.99 : 0.98);
  EXPECT_LE(r.be.mean, preset == "harsh" ? 0.6 : 0.4);
  checkChain(seg);
  EXPECT_EQ(seg.flags, 0u) << seg.reason;
  const Camera cam = frontCamera();
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(cam, openGapPoint())), 0);
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(cam, enclosedHolePoint())), 0);
}

INSTANTIATE_TEST_SUITE_P(Presets, Realism,
                         ::testing::Combine(::testing::Values("clean", "studio", "harsh"),
                                            ::testing::Values(uint64_t{1}, uint64_t{7})),
                         [](const auto& info) {
                           return std::get<0>(info.param) + "_" +
                                  std::to_string(std::get<1>(info.param));
                         });

TEST(Segment, SphereOnHarshBackdrop) {
  Segmentation seg;
  RenderMesh sphere = makeUvSphere({0, 0.95f, 0}, 0.5f, 32, 48);
  const auto r = checkScene("sphere_harsh", sphere, RealismOptions::harsh(3), &seg);
  EXPECT_GE(r.iou, 0.98);
  checkChain(seg);
}

TEST(Segment, EmptyStudioIsNoPerson) {
  Segmentation seg;
  RenderMesh nothing = makeBox({50, 50, 50}, {51, 51, 51});  // behind the camera
  const RenderOutput r = renderScene(nothing, RealismOptions::harsh(2));
  Segmenter s;
  s.segment(r.colour, &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kNoPerson);
  EXPECT_NE(seg.reason.find("no person"), std::string::npos) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagEmpty);
  EXPECT_EQ(cv::countNonZero(seg.mask), 0);
  EXPECT_TRUE(seg.chain.empty());
}

TEST(Segment, TwoPeopleRaiseSeveralBlobs) {
  RenderMesh two = blockPerson(-0.6f);
  appendMesh(two, blockPerson(0.6f));
  Segmentation seg;
  const RenderOutput r = renderScene(two, RealismOptions::studio(4));
  Segmenter s;
  s.segment(r.colour, &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kOk);
  EXPECT_TRUE(seg.flags & kFlagSeveralBlobs) << seg.reason;
  EXPECT_NE(seg.reason.find("other large blob"), std::string::npos) << seg.reason;
  EXPECT_EQ(seg.blobs, 2);
  cv::imwrite(outDir() + "/two_people.png", overlay(r.colour, seg.mask, cv::Mat(), seg.chain));
}

TEST(Segment, KeyColouredBeltIsBridged) {
  // A belt in the key's colour cuts the person in two: the pieces are joined, the belt filled.
  RenderMesh m = blockPerson();
  appendMesh(m, colouredBox({-0.19f, 0.92f, -0.11f}, {0.19f, 0.97f, 0.11f}, {190, 80, 30}));
  Segmentation seg;
  const auto r = checkScene("key_belt", m, RealismOptions::studio(7), &seg);
  EXPECT_GE(r.iou, 0.98) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagJoinedPieces) << seg.reason;
  EXPECT_FALSE(seg.flags & kFlagSeveralBlobs) << seg.reason;
  EXPECT_NE(seg.reason.find("bands of the key's colour"), std::string::npos) << seg.reason;
  // The open gap under the hanging arm is not bridged.
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), openGapPoint())), 0);
  // Without joining, only one piece is the person.
  SegmenterOptions never;
  never.joinGapFraction = 0;
  Segmentation cut;
  const auto rc = checkScene("key_belt_unjoined", m, RealismOptions::studio(7), &cut, never);
  EXPECT_LT(rc.iou, 0.9);
  EXPECT_FALSE(cut.flags & kFlagJoinedPieces);
}

TEST(Segment, KeyColouredStripesAreFilled) {
  // Three stripes in the key's colour across the torso and the hanging arm: the person comes
  // back whole, the gaps under the arm and between the legs stay open.
  RenderMesh m = blockPerson();
  for (float y : {1.05f, 1.20f, 1.35f}) {
    appendMesh(m, colouredBox({-0.185f, y, -0.105f}, {0.185f, y + 0.04f, 0.105f}, {190, 80, 30}));
    appendMesh(m, colouredBox({0.245f, y, -0.055f}, {0.335f, y + 0.04f, 0.055f}, {190, 80, 30}));
  }
  Segmentation seg;
  const auto r = checkScene("key_stripes", m, RealismOptions::studio(8), &seg);
  EXPECT_GE(r.iou, 0.98) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagJoinedPieces) << seg.reason;
  EXPECT_FALSE(seg.flags & kFlagSeveralBlobs) << seg.reason;
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), openGapPoint())), 0);
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), {0.0, 0.5, 0.0})), 0);  // legs' gap
}

// A shirt of light blue and dark teal stripes, both close to the key's colour (subject 81
// of the studio): the light ones are within the standard tolerance of the key, so the person
// falls into pieces. On a screen whose spread allows it, the tighter second try brings it back.
RenderMesh stripedShirtPerson() {
  RenderMesh m = blockPerson();
  bool light = true;
  for (float y = 0.93f; y < 1.47f; y += 0.045f, light = !light) {
    const cv::Vec3b c = light ? cv::Vec3b(214, 122, 34) : cv::Vec3b(115, 74, 31);
    appendMesh(m, colouredBox({-0.19f, y, -0.11f}, {0.19f, y + 0.045f, 0.11f}, c));
  }
  return m;
}

TEST(Segment, ClothesCloseToTheKeyAreKeyedTighterOnACleanScreen) {
  const RenderMesh m = stripedShirtPerson();
  Segmentation seg;
  const auto r = checkScene("key_like_shirt", m, RealismOptions::studio(9), &seg);
  EXPECT_GE(r.iou, 0.97) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagKeyLikeClothes) << seg.reason;
  EXPECT_FALSE(seg.flags & kFlagCameApart) << seg.reason;
  EXPECT_NE(seg.reason.find("tighter tolerance"), std::string::npos) << seg.reason;
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), openGapPoint())), 0);
  // At the standard tolerance alone the person falls apart, and says so.
  SegmenterOptions fixed;
  fixed.weakNoiseFactor = 0;
  fixed.darkRetryBias = 0;
  Segmentation apart;
  const auto ra = checkScene("key_like_shirt_fixed", m, RealismOptions::studio(9), &apart, fixed);
  EXPECT_TRUE(apart.flags & (kFlagCameApart | kFlagSeveralBlobs)) << apart.reason;
  EXPECT_FALSE(apart.flags & kFlagKeyLikeClothes);
  EXPECT_LT(ra.iou, 0.9);
}

TEST(Segment, AKeptSecondTryLeavesNothingBehindForTheNextFrame) {
  // The tighter tolerance is the second try's only: the next frame, an ordinary person, comes
  // out exactly as from a fresh segmenter.
  Segmenter used;
  Segmentation seg;
  used.segment(renderScene(stripedShirtPerson(), RealismOptions::studio(9)).colour, &seg);
  ASSERT_TRUE(seg.flags & kFlagKeyLikeClothes) << seg.reason;
  const cv::Mat next = renderScene(blockPerson(), RealismOptions::studio(3)).colour;
  used.segment(next, &seg);
  Segmentation fresh;
  Segmenter().segment(next, &fresh);
  EXPECT_EQ(seg.flags, fresh.flags) << seg.reason;
  EXPECT_EQ(seg.reason, fresh.reason);
  EXPECT_EQ(cv::countNonZero(seg.mask != fresh.mask), 0);
  // A given key has no border strip to measure: no second try.
  SegmenterOptions given;
  given.keyMode = KeyMode::kGiven;
  given.keyColour = seg.keyColour;
  Segmentation g;
  Segmenter(given).segment(renderScene(stripedShirtPerson(), RealismOptions::studio(9)).colour, &g);
  EXPECT_FALSE(g.flags & kFlagKeyLikeClothes) << g.reason;
}

TEST(Segment, ANoisyScreenIsClassifiedOnASmoothedImage) {
  // The harsh preset's noise reaches the standard tolerance on the screen itself: the classes
  // come from a 3x3 mean of the image, whose strip is quiet enough for the tighter try.
  const RenderMesh m = stripedShirtPerson();
  Segmentation seg;
  const auto r = checkScene("key_like_shirt_harsh", m, RealismOptions::harsh(9), &seg);
  EXPECT_GE(r.iou, 0.95) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagKeyLikeClothes) << seg.reason;
  EXPECT_FALSE(seg.flags & kFlagCameApart) << seg.reason;
  SegmenterOptions raw;
  raw.smoothAboveNoise = 0;
  Segmentation unsmoothed;
  Segmenter(raw).segment(renderScene(m, RealismOptions::harsh(9)).colour, &unsmoothed);
  // Too noisy for the tighter try (its navy stripes' notches are filled, and said so).
  EXPECT_EQ(unsmoothed.reason.find("tighter tolerance"), std::string::npos) << unsmoothed.reason;
  // A person without such clothes never gets the tighter try.
  Segmentation plain;
  Segmenter s;
  s.segment(renderScene(blockPerson(), RealismOptions::harsh(9)).colour, &plain);
  EXPECT_FALSE(plain.flags & kFlagKeyLikeClothes) << plain.reason;
  s.segment(renderScene(blockPerson(), RealismOptions::studio(9)).colour, &plain);
  EXPECT_FALSE(plain.flags & kFlagKeyLikeClothes) << plain.reason;
}

TEST(Segment, NavySleevesOnANoisyScreenKeepTheArmOn) {
  // Navy (the key's chromaticity, darker) upper arm and shoulder in the harsh preset's noise:
  // pixel by pixel much of the sleeve falls below the weak threshold (this thick arm keeps
  // its link; the studio's subject 105 lost both bare arms); on the 3x3 mean it holds.
  RenderMesh m = blockPerson();
  const cv::Vec3b navy(109, 46, 40);
  appendMesh(m, colouredBox({0.245f, 1.18f, -0.055f}, {0.335f, 1.485f, 0.055f}, navy));
  appendMesh(m, colouredBox({0.165f, 1.395f, -0.055f}, {0.335f, 1.485f, 0.055f}, navy));
  Segmentation seg;
  const auto r = checkScene("navy_sleeve_harsh", m, RealismOptions::harsh(6), &seg);
  EXPECT_GE(r.iou, 0.97) << seg.reason;
  EXPECT_FALSE(seg.flags & kFlagCameApart) << seg.reason;
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), {0.29, 1.0, 0.06})), 255);  // forearm
  SegmenterOptions raw;
  raw.smoothAboveNoise = 0;
  Segmentation unsmoothed;
  const auto ru = checkScene("navy_sleeve_harsh_unsmoothed", m, RealismOptions::harsh(6),
                             &unsmoothed, raw);
  EXPECT_GT(r.iou - ru.iou, 0.01);  // 0.997 against 0.981
}

TEST(Segment, ANavyShirtOnABlueScreenIsToldApartByBrightness) {
  // A shirt with sleeves in the key's chromaticity, darker (studio subject 318: the screen's
  // colour at 45 % of its brightness): chroma alone takes it for the screen, and the person
  // falls into a head, two hands and the legs. The dark try greys dark pixels before taking
  // chromaticity, which tells the shirt from the screen by its brightness.
  RenderMesh m = blockPerson();
  const cv::Vec3b navy(90, 37, 14);
  auto add = [&](Eigen::Vector3f a, Eigen::Vector3f b) { appendMesh(m, colouredBox(a, b, navy)); };
  add({-0.185f, 0.88f, -0.105f}, {0.185f, 1.5f, 0.105f});     // shirt
  add({0.165f, 1.395f, -0.055f}, {0.335f, 1.485f, 0.055f});   // left shoulder
  add({0.245f, 0.95f, -0.055f}, {0.335f, 1.485f, 0.055f});    // left sleeve
  add({-0.385f, 1.395f, -0.055f}, {-0.165f, 1.485f, 0.055f}); // right shoulder
  add({-0.385f, 1.05f, -0.055f}, {-0.275f, 1.485f, 0.055f});  // right sleeve
  // Trousers join the legs below the shirt (apart, each would stand on the floor beside the
  // other, as a second person does, and no second try takes that in).
  appendMesh(m, colouredBox({-0.17f, 0.78f, -0.07f}, {0.17f, 0.9f, 0.07f}, {100, 120, 140}));
  Segmentation seg;
  const auto r = checkScene("navy_shirt", m, RealismOptions::studio(4), &seg);
  EXPECT_GE(r.iou, 0.97) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagKeyLikeClothes) << seg.reason;
  EXPECT_FALSE(seg.flags & (kFlagCameApart | kFlagSeveralBlobs)) << seg.reason;
  EXPECT_NE(seg.reason.find("brightness"), std::string::npos) << seg.reason;
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), openGapPoint())), 0);
  // Chroma alone: the person falls apart, and says so.
  SegmenterOptions chromaOnly;
  chromaOnly.darkRetryBias = 0;
  Segmentation apart;
  const auto ra = checkScene("navy_shirt_chroma_only", m, RealismOptions::studio(4), &apart,
                             chromaOnly);
  EXPECT_TRUE(apart.flags & (kFlagCameApart | kFlagSeveralBlobs)) << apart.reason;
  EXPECT_LT(ra.iou, 0.9);
  std::printf("[segment] navy shirt: IoU %.4f with the dark try, %.4f with chroma alone\n", r.iou,
              ra.iou);
  // The tables come back after the try: the next frame, an ordinary person, comes out exactly
  // as from a fresh segmenter.
  Segmenter used;
  Segmentation first, next, fresh;
  used.segment(renderScene(m, RealismOptions::studio(4)).colour, &first);
  ASSERT_NE(first.reason.find("brightness"), std::string::npos) << first.reason;
  const cv::Mat ordinary = renderScene(blockPerson(), RealismOptions::studio(5)).colour;
  used.segment(ordinary, &next);
  Segmenter().segment(ordinary, &fresh);
  EXPECT_EQ(next.flags, fresh.flags) << next.reason;
  EXPECT_EQ(next.reason, fresh.reason);
  EXPECT_EQ(cv::countNonZero(next.mask != fresh.mask), 0);
  // An ordinary person never gets it: the same mask as without it.
  for (const RealismOptions& realism : {RealismOptions::studio(4), RealismOptions::harsh(4)}) {
    const cv::Mat img = renderScene(blockPerson(), realism).colour;
    Segmentation a, b;
    Segmenter().segment(img, &a);
    Segmenter(chromaOnly).segment(img, &b);
    EXPECT_EQ(cv::countNonZero(a.mask != b.mask), 0);
    EXPECT_EQ(a.reason, b.reason);
  }
}

TEST(Segment, AForearmCutOffByAKeyColouredSleeveIsNotLostSilently) {
  // The upper arm and the shoulder in the key's colour: the forearm is a piece of its own,
  // 4-5 % of the person, beside the torso (not stacked, so not joined). It is left out of the
  // mask, and the flag and the reason say that the person came apart.
  RenderMesh m = blockPerson();
  const cv::Vec3b key(190, 80, 30);
  appendMesh(m, colouredBox({0.245f, 1.18f, -0.055f}, {0.335f, 1.485f, 0.055f}, key));
  appendMesh(m, colouredBox({0.165f, 1.395f, -0.055f}, {0.335f, 1.485f, 0.055f}, key));
  Segmentation seg;
  Segmenter s;
  s.segment(renderScene(m, RealismOptions::studio(4)).colour, &seg);
  ASSERT_EQ(seg.status, SegmentStatus::kOk) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagCameApart) << seg.reason;
  EXPECT_NE(seg.reason.find("came apart"), std::string::npos) << seg.reason;
  EXPECT_EQ(seg.mask.at<uint8_t>(pixelOf(frontCamera(), {0.29, 1.0, 0.06})), 0);  // forearm
  // A box of that size standing on the floor beside the person is not a piece of it.
  RenderMesh prop = blockPerson();
  appendMesh(prop, colouredBox({0.26f, 0.0f, -0.05f}, {0.34f, 0.32f, 0.05f}, {60, 140, 60}));
  s.segment(renderScene(prop, RealismOptions::studio(4)).colour, &seg);
  EXPECT_FALSE(seg.flags & kFlagCameApart) << seg.reason;
}

TEST(Segment, TwoPeopleSideBySideAreNotJoined) {
  RenderMesh two = blockPerson(-0.45f);
  appendMesh(two, blockPerson(0.45f));
  Segmentation seg;
  Segmenter s;
  s.segment(renderScene(two, RealismOptions::clean()).colour, &seg);
  EXPECT_FALSE(seg.flags & kFlagJoinedPieces) << seg.reason;
  EXPECT_TRUE(seg.flags & kFlagSeveralBlobs) << seg.reason;
  EXPECT_FALSE(seg.flags & (kFlagCameApart | kFlagKeyLikeClothes)) << seg.reason;
  // Closer than the join gap, with the studio's contact shadows on the floor between them:
  // still two people, not one that came apart, and no tighter try joins them.
  RenderMesh close = blockPerson(-0.4f);
  appendMesh(close, blockPerson(0.4f));
  s.segment(renderScene(close, RealismOptions::studio(2)).colour, &seg);
  EXPECT_TRUE(seg.flags & kFlagSeveralBlobs) << seg.reason;
  EXPECT_FALSE(seg.flags & (kFlagCameApart | kFlagKeyLikeClothes | kFlagJoinedPieces))
      << seg.reason;
  EXPECT_LT(seg.bbox.width, 200) << seg.reason;  // one person wide, not two
}

TEST(Segment, CutByTheBorderIsFlagged) {
  Segmentation seg;
  const RenderOutput r = renderScene(blockPerson(1.35f), RealismOptions::studio(5));
  Segmenter s;
  s.segment(r.colour, &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kOk);
  EXPECT_TRUE(seg.flags & kFlagTouchesBorder) << seg.reason;
  EXPECT_NE(seg.reason.find("right"), std::string::npos) << seg.reason;
  checkChain(seg);
  EXPECT_GE(maskIou(seg.mask, r.mask), 0.99);  // the 2-3 px gap between the legs stays open
  cv::imwrite(outDir() + "/cut_by_border.png", overlay(r.colour, seg.mask, r.mask, seg.chain));
}

TEST(Segment, BadInputsGiveAStatus) {
  Segmenter s;
  Segmentation seg;
  s.segment(cv::Mat(), &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kBadInput);
  s.segment(cv::Mat(10, 10, CV_8U, cv::Scalar(3)), &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kBadInput);
  EXPECT_NE(seg.reason.find("BGR"), std::string::npos);
  s.segment(cv::Mat(10, 10, CV_32FC3, cv::Scalar(0.5, 0.2, 0.1)), &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kBadInput);
  for (cv::Size sz : {cv::Size(1, 1), cv::Size(1, 7), cv::Size(9, 1), cv::Size(3, 3)}) {
    s.segment(cv::Mat(sz, CV_8UC3, cv::Scalar(190, 80, 30)), &seg);
    EXPECT_EQ(seg.status, SegmentStatus::kNoPerson) << sz << seg.reason;
    s.segment(cv::Mat(sz, CV_8UC3, cv::Scalar(100, 100, 100)), &seg);
    EXPECT_NE(seg.status, SegmentStatus::kOk) << sz;
  }
  // No blue screen at all: grey and black frames.
  s.segment(cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128)), &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kBadKey);
  EXPECT_NE(seg.reason.find("no key colour"), std::string::npos) << seg.reason;
  s.segment(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0, 0, 0)), &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kBadKey);
  // A non-continuous view (a sub-rectangle) works like a copy.
  const RenderOutput r = renderScene(blockPerson(), RealismOptions::studio(1));
  const cv::Rect sub(20, 10, 600, 460);
  Segmentation a, b;
  s.segment(r.colour(sub), &a);
  s.segment(r.colour(sub).clone(), &b);
  EXPECT_EQ(a.status, SegmentStatus::kOk);
  EXPECT_EQ(cv::countNonZero(a.mask != b.mask), 0);
  // Plate-difference mode without a plate.
  SegmenterOptions po;
  po.method = SegmentMethod::kPlateDifference;
  Segmenter p(po);
  p.segment(r.colour, &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kBadKey);
  EXPECT_FALSE(p.setCleanPlate(cv::Mat()).isOk());
}

TEST(Segment, OptionsValidate) {
  SegmenterOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.weakThreshold = 0.7;
  EXPECT_FALSE(o.validate().isOk());
  o = {};
  o.morphRadiusPx = -1;
  EXPECT_FALSE(o.validate().isOk());
  o = {};
  o.keyMode = KeyMode::kGiven;
  o.keyColour = {120, 120, 120};
  EXPECT_FALSE(o.validate().isOk());
  EXPECT_NE(o.validate().message().find("grey"), std::string::npos);
  o = {};
  o.minAreaFraction = 0.9;
  EXPECT_FALSE(o.validate().isOk());
  o = {};
  o.joinGapFraction = 0.5;
  EXPECT_FALSE(o.validate().isOk());
  EXPECT_NE(o.validate().message().find("joinGapFraction"), std::string::npos);
  o = {};
  o.darkRetryBias = o.darkBias;  // would not be darker than the first try: say so
  EXPECT_FALSE(o.validate().isOk());
  EXPECT_NE(o.validate().message().find("darkRetryBias"), std::string::npos);
  o.darkRetryBias = 0;  // off
  EXPECT_TRUE(o.validate().isOk());
}

// Enclosed holes on a drawn image: a small key-coloured one is filled, a large one stays, a
// large one of a colour that is not the key (but below the weak threshold) is filled.
TEST(Segment, EnclosedHoles) {
  const cv::Vec3b key(190, 80, 30);
  // A colour between the key and grey whose score is between keyLike and weak.
  cv::Vec3b nearKey = key;
  for (double t = 0; t <= 1.0; t += 0.01) {
    cv::Vec3b c;
    for (int i = 0; i < 3; ++i) c[i] = cv::saturate_cast<uint8_t>(key[i] * (1 - t) + 150 * t);
    const double d = chromaDistance(c, key);
    if (d > 0.16 && d < 0.22) {
      nearKey = c;
      break;
    }
  }
  ASSERT_NE(nearKey, key);
  cv::Mat img(480, 640, CV_8UC3, cv::Scalar(key[0], key[1], key[2]));
  cv::rectangle(img, cv::Rect(200, 60, 240, 380), cv::Scalar(90, 110, 160), cv::FILLED);
  cv::rectangle(img, cv::Rect(220, 80, 8, 8), cv::Scalar(key[0], key[1], key[2]), cv::FILLED);
  cv::rectangle(img, cv::Rect(250, 100, 60, 60), cv::Scalar(key[0], key[1], key[2]), cv::FILLED);
  cv::rectangle(img, cv::Rect(330, 220, 60, 60), cv::Scalar(nearKey[0], nearKey[1], nearKey[2]),
                cv::FILLED);
  Segmenter s;
  Segmentation seg;
  s.segment(img, &seg);
  ASSERT_EQ(seg.status, SegmentStatus::kOk) << seg.reason;
  EXPECT_EQ(seg.mask.at<uint8_t>(84, 224), 255);   // small key hole: filled
  EXPECT_EQ(seg.mask.at<uint8_t>(130, 280), 0);    // large key hole: kept
  EXPECT_EQ(seg.mask.at<uint8_t>(250, 360), 255);  // large subject-coloured hole: filled
  EXPECT_EQ(seg.area, 240 * 380 - 60 * 60);
  EXPECT_EQ(seg.bbox, cv::Rect(200, 60, 240, 380));
  cv::imwrite(outDir() + "/holes.png", overlay(img, seg.mask, cv::Mat(), seg.chain));
}

TEST(Segment, GivenAndPlateKeyModes) {
  const RenderOutput r = renderScene(blockPerson(), RealismOptions::studio(9));
  const RenderOutput plate =
      renderScene(makeBox({50, 50, 50}, {51, 51, 51}), RealismOptions::studio(9));
  SegmenterOptions g;
  g.keyMode = KeyMode::kGiven;
  Segmenter sg(g);
  Segmentation a;
  sg.segment(r.colour, &a);
  EXPECT_GE(maskIou(a.mask, r.mask), 0.98);
  SegmenterOptions p;
  p.keyMode = KeyMode::kPlate;
  Segmenter sp(p);
  Segmentation b;
  sp.segment(r.colour, &b);
  EXPECT_EQ(b.status, SegmentStatus::kBadKey);
  ASSERT_TRUE(sp.setCleanPlate(plate.colour).isOk());
  sp.segment(r.colour, &b);
  EXPECT_GE(maskIou(b.mask, r.mask), 0.98);
}

TEST(Segment, CleanPlateDifferenceWithoutBlueScreen) {
  RenderOptions ro;
  ro.background = {190, 150, 200};  // a lilac wall
  ro.realism = RealismOptions::studio(11);
  const Camera cam = frontCamera();
  auto plate = renderView(makeBox({50, 50, 50}, {51, 51, 51}), cam, ro);
  auto frame = renderView(blockPerson(), cam, ro);
  ASSERT_TRUE(plate.isOk() && frame.isOk());
  SegmenterOptions o;
  o.method = SegmentMethod::kPlateDifference;
  Segmenter s(o);
  ASSERT_TRUE(s.setCleanPlate(plate->colour).isOk());
  Segmentation seg;
  s.segment(frame->colour, &seg);
  ASSERT_EQ(seg.status, SegmentStatus::kOk) << seg.reason;
  const double v = maskIou(seg.mask, frame->mask);
  std::printf("[segment] plate difference       IoU %.4f\n", v);
  EXPECT_GE(v, 0.97);
  cv::imwrite(outDir() + "/plate_difference.png",
              overlay(frame->colour, seg.mask, frame->mask, seg.chain));
  checkChain(seg);
}

TEST(Segment, DespillRemovesBlueFromTheRim) {
  const RenderOutput r = renderScene(blockPerson(), RealismOptions::harsh(2));
  SegmenterOptions o;
  o.despill = true;
  o.computeAlpha = true;
  Segmenter s(o);
  Segmentation seg;
  s.segment(r.colour, &seg);
  ASSERT_EQ(seg.status, SegmentStatus::kOk);
  ASSERT_FALSE(seg.despilled.empty());
  ASSERT_FALSE(seg.alpha.empty());
  const cv::Mat rim = maskBoundary(seg.mask);
  double before = 0, after = 0;
  int n = 0;
  for (int y = 0; y < rim.rows; ++y) {
    for (int x = 0; x < rim.cols; ++x) {
      if (!rim.at<uint8_t>(y, x)) continue;
      const cv::Vec3b a = r.colour.at<cv::Vec3b>(y, x), b = seg.despilled.at<cv::Vec3b>(y, x);
      before += a[0] - std::max(a[1], a[2]);
      after += b[0] - std::max(b[1], b[2]);
      ++n;
      EXPECT_LE(b[0], std::max(b[1], b[2]));
    }
  }
  std::printf("[segment] despill: rim blue excess %.1f -> %.1f grey levels\n", before / n,
              after / n);
  EXPECT_GT(before / n, 10.0);
  // Far from the rim the image is untouched.
  EXPECT_EQ(r.colour.at<cv::Vec3b>(5, 5), seg.despilled.at<cv::Vec3b>(5, 5));
  cv::imwrite(outDir() + "/despilled.png", seg.despilled);
  cv::imwrite(outDir() + "/alpha.png", seg.alpha);
}

// Random images of random sizes (noise, key with random blobs and rings): every call returns
// a status and, with a person, a consistent mask and chain.
TEST(Segment, RandomImagesNeverBreakIt) {
  std::mt19937 rng(1234);
  Segmenter s;
  SegmenterOptions o2;
  o2.minBlobAreaPx = 1;
  o2.minPersonAreaPx = 1;
  o2.maxFilledHoleAreaPx = 0;
  o2.despill = true;
  o2.computeAlpha = true;
  Segmenter tiny(o2);
  int withPerson = 0;
  for (int i = 0; i < 300; ++i) {
    const int w = 1 + static_cast<int>(rng() % 96), h = 1 + static_cast<int>(rng() % 96);
    cv::Mat img(h, w, CV_8UC3);
    if (i % 3 == 0) {
      cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(256));
    } else {
      img.setTo(cv::Scalar(190, 80, 30));
      const int n = static_cast<int>(rng() % 6);
      for (int k = 0; k < n; ++k) {
        const cv::Point c(static_cast<int>(rng() % w), static_cast<int>(rng() % h));
        const int r = 1 + static_cast<int>(rng() % 30);
        const cv::Scalar col(rng() % 256, rng() % 256, rng() % 256);
        cv::circle(img, c, r, col, rng() % 2 ? cv::FILLED : 1 + static_cast<int>(rng() % 3));
      }
    }
    for (Segmenter* seg : {&s, &tiny}) {
      Segmentation out;
      seg->segment(img, &out);
      ASSERT_FALSE(out.reason.empty());
      if (out.status != SegmentStatus::kOk) continue;
      ++withPerson;
      ASSERT_EQ(out.mask.size(), img.size());
      EXPECT_TRUE(isClosed8Connected(out.chain)) << i;
      auto back = decodeChain(out.chain.front(), out.chainCode);
      ASSERT_TRUE(back.has_value()) << i;
      EXPECT_EQ(*back, out.chain);
      EXPECT_EQ(out.area, cv::countNonZero(out.mask));
      for (const cv::Point& p : out.chain) ASSERT_EQ(out.mask.at<uint8_t>(p), 255);
    }
  }
  EXPECT_GT(withPerson, 50);
}

TEST(Segment, GreenScreenAfterBlueRetunesTheKey) {
  RenderMesh sphere = makeUvSphere({0, 0.95f, 0}, 0.45f, 24, 32);
  const Camera cam = frontCamera();
  RenderOptions ro;
  ro.realism = RealismOptions::studio(6);
  auto blue = renderView(sphere, cam, ro);
  ro.background = {70, 180, 60};
  auto green = renderView(sphere, cam, ro);
  ASSERT_TRUE(blue.isOk() && green.isOk());
  Segmenter s;
  Segmentation a, b;
  s.segment(blue->colour, &a);
  s.segment(green->colour, &b);
  EXPECT_GE(maskIou(a.mask, blue->mask), 0.99);
  EXPECT_GE(maskIou(b.mask, green->mask), 0.99);
  EXPECT_NEAR(b.keyColour[1], 180, 6);
  EXPECT_EQ(s.currentKey(), b.keyColour);
}

TEST(Segment, ImplausibleAreaIsFlagged) {
  const Camera cam = frontCamera();
  auto r = renderView(makeUvSphere({0, 0.95f, 0}, 0.08f, 16, 24), cam, {});
  ASSERT_TRUE(r.isOk());
  SegmenterOptions o;
  o.minAreaFraction = 0.01;  // a person is larger than this ball
  Segmenter s(o);
  Segmentation seg;
  s.segment(r->colour, &seg);
  EXPECT_EQ(seg.status, SegmentStatus::kOk);
  EXPECT_TRUE(seg.flags & kFlagImplausibleArea) << seg.reason;
  EXPECT_NE(seg.reason.find("implausible area"), std::string::npos);
}

TEST(Segment, Deterministic) {
  const RenderOutput r = renderScene(blockPerson(), RealismOptions::harsh(5));
  Segmenter s;
  Segmentation a, b;
  s.segment(r.colour, &a);
  Segmenter s2;
  s2.segment(r.colour, &b);
  EXPECT_EQ(cv::countNonZero(a.mask != b.mask), 0);
  EXPECT_EQ(a.chainCode, b.chainCode);
}

}  // namespace
}  // namespace modelcap
