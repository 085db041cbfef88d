// The segmenter on the parametric subjects of common/body (textured clothing, hair, shoes), and
// on the studio's captures of subjects whose clothes are of the key's hue.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/body/subject.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/segment/chain.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "modelcap/studio/studio.hpp"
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

// One view of a studio capture (frame 0), as `modelcap studio render` writes it.
const StudioView& studioView(uint64_t seed, const std::string& realism, const std::string& view) {
  static std::map<std::string, std::pair<std::unique_ptr<Studio>, StudioFrame>> cache;
  auto& entry = cache[std::to_string(seed) + realism];
  if (!entry.first) {
    StudioOptions o;
    o.subjectSeed = seed;
    o.realism = realism;
    auto st = Studio::create(o);
    MC_CHECK(st.isOk(), st.status().toString());
    entry.first = std::move(*st);
    MC_CHECK(entry.first->frame(0, &entry.second).isOk(), "studio frame");
  }
  const auto& cams = entry.first->cameras();
  for (size_t v = 0; v < cams.size(); ++v) {
    if (cams[v].name == view) return entry.second.views[v];
  }
  MC_CHECK(false, "no such view");
  return entry.second.views[0];
}

double segmentedIou(const StudioView& v, const SegmenterOptions& o, Segmentation* out,
                    const std::string& name) {
  const double iou = segmentAndMeasure(name, v.render.colour, v.render.mask, o, out).iou;
  EXPECT_EQ(out->status, SegmentStatus::kOk) << name << ": " << out->reason;
  return iou;
}

// Seen from the side, a light blue shirt (studio subject 305, harsh) cuts the head off the
// person: a piece stacked above it, further than a belt's width, which no band filling
// bridges. It counts as the person having come apart, so the tighter try runs and joins it.
TEST(StudioSubjects, AHeadCutOffByAShirtOfTheKeysColourIsJoinedByTheTighterTry) {
  const StudioView& v = studioView(305, "harsh", "right");
  Segmentation seg;
  const double iou = segmentedIou(v, {}, &seg, "studio305_right_harsh");
  EXPECT_GE(iou, 0.87);  // measured 0.909; 0.725 (head and shirt left out, unflagged) before
  EXPECT_TRUE(seg.flags & kFlagKeyLikeClothes) << seg.reason;
  EXPECT_NE(seg.reason.find("tighter tolerance"), std::string::npos) << seg.reason;
  // The head is the person's.
  const cv::Rect truth = cv::boundingRect(v.render.mask);
  EXPECT_LE(std::abs(cv::boundingRect(seg.mask).y - truth.y), 3) << "the head top is missing";
}

// A navy shirt on the harsh screen (studio subject 318): the dark try tells the shirt from
// the screen by its brightness, and the contact shadows round the feet (the screen's hue,
// 60 % darker) would pass it too and join the feet to the image border. The floor zone keeps
// the standard classes.
TEST(StudioSubjects, TheDarkTryLeavesTheFloorShadowsOut) {
  const StudioView& v = studioView(318, "harsh", "right");
  Segmentation seg, noFloor;
  const double iou = segmentedIou(v, {}, &seg, "studio318_right_harsh");
  EXPECT_GE(iou, 0.95);  // measured 0.967; 0.518 (the legs alone) without the floor zone
  EXPECT_NE(seg.reason.find("brightness"), std::string::npos) << seg.reason;
  EXPECT_FALSE(seg.flags & (kFlagTouchesBorder | kFlagCameApart)) << seg.reason;
  SegmenterOptions o;
  o.floorFraction = 0;
  const double without = segmentedIou(v, o, &noFloor, "studio318_right_harsh_no_floor_zone");
  // Without it the dark try takes the shadows in down to the border, and is refused: the
  // legs alone are left.
  EXPECT_EQ(noFloor.reason.find("brightness"), std::string::npos) << noFloor.reason;
  EXPECT_LT(without, 0.8);
}

// Navy stripes meeting the backdrop bite notches into the outline where chroma takes them
// for the screen (studio subject 315, harsh: white stripes keep the person in one piece, so
// no second try runs). Darker than the screen beside them, they are filled.
TEST(StudioSubjects, NavyStripesLeaveNoNotchesInTheOutline) {
  SegmenterOptions off;
  off.notchRadiusFraction = 0;
  double sum = 0, sumOff = 0;
  for (const char* view : {"front", "left", "back", "right"}) {
    const StudioView& v = studioView(315, "harsh", view);
    Segmentation seg, without;
    const double iou = segmentedIou(v, {}, &seg, str("studio315_", view, "_harsh"));
    const double iouOff = segmentedIou(v, off, &without, str("studio315_", view, "_harsh_no_notches"));
    EXPECT_GE(iou, iouOff - 0.002) << view;
    sum += iou;
    sumOff += iouOff;
  }
  std::printf("[segment] subject 315 harsh: IoU %.4f with notches filled, %.4f without\n", sum / 4,
              sumOff / 4);
  EXPECT_GE(sum / 4, sumOff / 4 + 0.015);  // measured 0.940 -> 0.969
  // An ordinary person's outline has no such notches: a plain shirt is left as it was.
  for (const char* realism : {"clean", "studio", "harsh"}) {
    const StudioView& v = studioView(1, realism, "front");
    Segmentation seg, without;
    Segmenter().segment(v.render.colour, &seg);
    Segmenter(off).segment(v.render.colour, &without);
    EXPECT_LE(cv::countNonZero(seg.mask != without.mask), 0.002 * seg.area) << realism;
    EXPECT_FALSE(seg.flags & kFlagKeyLikeClothes) << realism << ": " << seg.reason;
  }
}

// Per-pixel noise on a plainly blue screen is a slope, not a cliff: the key is still found and
// the mask degrades gradually, with kFlagNoisy saying why. Held out: subject 7 (not one the
// segmenter was tuned on), clean realism plus Gaussian noise of sigma grey levels per channel.
TEST(StudioSubjects, NoiseOnTheScreenDegradesTheMaskGradually) {
  double previous = 1.0;
  for (double sigma : {0.0, 10.0, 20.0, 30.0}) {
    double sum = 0;
    for (const char* view : {"front", "left"}) {
      const StudioView& v = studioView(7, "clean", view);
      cv::Mat noisy = v.render.colour.clone();
      if (sigma > 0) {
        cv::Mat noise(noisy.size(), CV_16SC3);
        cv::RNG rng(20261222);
        rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(sigma));
        cv::Mat wide;
        noisy.convertTo(wide, CV_16SC3);
        wide += noise;
        wide.convertTo(noisy, CV_8UC3);  // saturating
      }
      Segmentation seg;
      const double iou = segmentAndMeasure(str("studio7_", view, "_noise", sigma), noisy,
                                           v.render.mask, {}, &seg)
                             .iou;
      ASSERT_EQ(seg.status, SegmentStatus::kOk) << "sigma " << sigma << ": " << seg.reason;
      EXPECT_EQ((seg.flags & kFlagNoisy) != 0, sigma >= 20) << "sigma " << sigma << ": " << seg.reason;
      if (sigma >= 20) EXPECT_NE(seg.reason.find("noisy"), std::string::npos) << seg.reason;
      sum += iou;
    }
    const double iou = sum / 2;
    std::printf("[segment] subject 7, noise sigma %.0f: IoU %.4f\n", sigma, iou);
    // Gradual: never more than a few points per step of 10 grey levels.
    EXPECT_GE(iou, previous - 0.03) << "sigma " << sigma;
    EXPECT_GE(iou, sigma <= 10 ? 0.99 : sigma <= 20 ? 0.97 : 0.94) << "sigma " << sigma;
    previous = iou;
  }
  // A darker screen spreads the same noise over more chromaticity: sigma 20 at 60 % of the
  // light found no key before (IoU 0).
  for (const char* view : {"front", "left"}) {
    const StudioView& v = studioView(7, "clean", view);
    cv::Mat dark, noise(v.render.colour.size(), CV_16SC3);
    v.render.colour.convertTo(dark, CV_16SC3, 0.6);
    cv::RNG rng(7);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(20));
    dark += noise;
    cv::Mat noisy;
    dark.convertTo(noisy, CV_8UC3);
    Segmentation seg;
    const double iou =
        segmentAndMeasure(str("studio7_", view, "_dark_noise20"), noisy, v.render.mask, {}, &seg).iou;
    ASSERT_EQ(seg.status, SegmentStatus::kOk) << seg.reason;
    EXPECT_TRUE(seg.flags & kFlagNoisy) << seg.reason;
    EXPECT_GE(iou, 0.95) << view;
  }
}

}  // namespace
}  // namespace modelcap
