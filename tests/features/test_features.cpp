// The feature detector (paper section 2.3) against the studio's ground truth, its invariants,
// left/right consistency between front and back, and every bad input a user can give it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "modelcap/core/strings.hpp"
#include "modelcap/evaluation/metrics.hpp"
#include "modelcap/evaluation/segmentation_eval.hpp"
#include "modelcap/features/features.hpp"
#include "modelcap/segment/chain.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "modelcap/studio/studio.hpp"
#include "modelcap/studio/studio_capture.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;

std::string outDir() {
  const fs::path dir = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "features_png";
  fs::create_directories(dir);
  return dir.string();
}

// One rendered, segmented frame set of a studio subject, with its truth.
struct Scene {
  std::unique_ptr<Studio> studio;
  StudioFrame frame;
  std::vector<Segmentation> segs;
  std::vector<ViewSilhouette> views;
  std::vector<ViewFeatures> features;
};

const Scene& scene(uint64_t seed, const std::string& realism = "clean",
                   const std::string& motion = "", int frame = 0) {
  static std::map<std::string, std::unique_ptr<Scene>> cache;
  const std::string key = str(seed, realism, motion, "#", frame);
  auto& s = cache[key];
  if (s) return *s;
  s = std::make_unique<Scene>();
  StudioOptions o;
  o.subjectSeed = seed;
  o.realism = realism;
  o.motion = motion;
  auto st = Studio::create(o);
  MC_CHECK(st.isOk(), st.status().toString());
  s->studio = std::move(*st);
  MC_CHECK(s->studio->frame(frame, &s->frame).isOk(), "studio frame");
  const auto& cams = s->studio->cameras();
  s->segs.resize(cams.size());
  for (size_t v = 0; v < cams.size(); ++v) {
    Segmenter seg;
    seg.segment(s->frame.views[v].render.colour, &s->segs[v]);
    ViewSilhouette vs;
    vs.view = cams[v].name;
    vs.role = viewRoleOf(cams[v]);
    vs.camera = &cams[v];
    vs.mask = s->segs[v].mask;
    vs.chain = s->segs[v].chain;
    vs.hasPerson = s->segs[v].hasPerson();
    vs.image = s->frame.views[v].render.colour;
    s->views.push_back(vs);
  }
  FeatureDetector().detect(s->views, &s->features);
  return *s;
}

// The truth of a landmark in view v (pixel, and whether the camera sees it).
std::pair<cv::Point2d, bool> truthOf(const Scene& s, size_t v, Landmark l) {
  const auto& lms = s.studio->subject().landmarks;
  for (size_t i = 0; i < lms.size(); ++i) {
    if (lms[i].name != toString(l)) continue;
    const ViewPoint& p = s.frame.views[v].landmarks[i];
    return {{p.pixel.x(), p.pixel.y()}, p.inImage && (p.visible || !p.onMask)};
  }
  return {{0, 0}, false};
}

double errorOf(const Scene& s, size_t v, Landmark l) {
  const auto [t, seen] = truthOf(s, v, l);
  if (!seen) return -1;
  const cv::Point2d p = s.features[v].point(l).pixel;
  return std::hypot(p.x - t.x, p.y - t.y);
}

TEST(ViewRole, FromTheCalibrationOfTheOrthogonalRig) {
  auto rig = makeRig("orthogonal4", 640, 480);
  ASSERT_TRUE(rig.isOk());
  const ViewRole expect[] = {ViewRole::kFront, ViewRole::kLeft, ViewRole::kBack, ViewRole::kRight};
  for (size_t i = 0; i < 4; ++i) {
    double angle = 99;
    EXPECT_EQ(viewRoleOf((*rig)[i], &angle), expect[i]) << (*rig)[i].name;
    EXPECT_LT(angle, 1.0);
  }
  EXPECT_EQ(*parseViewRole("back"), ViewRole::kBack);
  auto bad = parseViewRole("top");
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.status().message().find("front, back, left or right"), std::string::npos);
  EXPECT_EQ(parseLandmark("l_armpit"), Landmark::kLeftArmpit);
  EXPECT_FALSE(parseLandmark("nose").has_value());
}

TEST(ViewRole, AnObliqueCameraIsFlagged) {
  auto rig = makeRig("ring8", 640, 480);
  ASSERT_TRUE(rig.isOk());
  // ring8: cam01 is 45 degrees between front and a side.
  ViewSilhouette v;
  v.view = (*rig)[1].name;
  v.camera = &(*rig)[1];
  v.role = viewRoleOf((*rig)[1]);
  v.mask = cv::Mat::zeros(480, 640, CV_8U);
  cv::ellipse(v.mask, {320, 300}, {40, 150}, 0, 0, 360, 255, cv::FILLED);
  ViewFeatures f;
  FeatureDetector().detectView(v, &f);
  EXPECT_TRUE(f.flags & kFeatureObliqueView) << f.reason;
  EXPECT_NE(f.reason.find("45 degrees"), std::string::npos) << f.reason;
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
}

TEST(Options, ValidateNamesTheField) {
  FeatureOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.hemRatio = 1.5;
  EXPECT_NE(o.validate().message().find("hem_ratio"), std::string::npos);
  o = {};
  o.neckFraction = 0.4;
  EXPECT_NE(o.validate().message().find("neck_fraction"), std::string::npos);
  o = {};
  o.armEdgeSearch = -1;
  EXPECT_NE(o.validate().message().find("arm_edge_search"), std::string::npos);
  o = {};
  o.armEdgeBend = -2;
  EXPECT_NE(o.validate().message().find("arm_edge_bend"), std::string::npos);
  o = {};
  o.legTopScaleMin = 2.0;  // above the maximum (1.5)
  EXPECT_NE(o.validate().message().find("leg_top_scale_min"), std::string::npos);
}

// Landmarks of several subjects against the truth, within the issue's mean targets.
TEST(Studio, LandmarksMatchTheTruth) {
  double extSum = 0, keySum = 0;
  int extN = 0, keyN = 0;
  for (uint64_t seed : {1, 2, 3, 4, 5, 6}) {
    const Scene& s = scene(seed);
    for (size_t v = 0; v < s.views.size(); ++v) {
      const ViewFeatures& f = s.features[v];
      for (Landmark l : f.reported) {
        const double e = errorOf(s, v, l);
        if (e < 0) continue;
        const bool key =
            l == Landmark::kLeftArmpit || l == Landmark::kRightArmpit || l == Landmark::kCrotch;
        EXPECT_LT(e, key ? 8.0 : 6.0) << "subject " << seed << " " << f.view << " " << toString(l);
        (key ? keySum : extSum) += e;
        ++(key ? keyN : extN);
      }
    }
  }
  ASSERT_GT(extN, 50);
  ASSERT_GT(keyN, 20);
  std::printf("[features] extremities mean %.2f px (%d), armpits+crotch mean %.2f px (%d)\n",
              extSum / extN, extN, keySum / keyN, keyN);
  EXPECT_LE(extSum / extN, 2.0);
  EXPECT_LE(keySum / keyN, 3.0);
}

// The H-Anim segment of each studio label id.
std::vector<std::string> segmentNames(const Scene& s) {
  std::vector<std::string> segOf;
  for (const auto& row : partLabelTable(s.studio->subject().skeleton)) {
    if (segOf.size() <= static_cast<size_t>(row.id)) segOf.resize(static_cast<size_t>(row.id) + 1);
    segOf[static_cast<size_t>(row.id)] = row.segment;
  }
  return segOf;
}

TEST(Studio, PartsMatchTheTruth) {
  for (uint64_t seed : {1, 2, 3}) {
    const Scene& s = scene(seed);
    const std::vector<std::string> segOf = segmentNames(s);
    for (size_t v = 0; v < s.views.size(); ++v) {
      const auto [pl, a] = truthOf(s, v, Landmark::kLeftArmpit);
      const auto [pr, b] = truthOf(s, v, Landmark::kRightArmpit);
      (void)a;
      (void)b;
      const cv::Mat truth =
          truthParts(s.frame.views[v].render.labels, segOf, 0.5 * (pl.y + pr.y));
      cv::Mat both;
      cv::bitwise_and(s.segs[v].mask != 0, s.frame.views[v].render.mask != 0, both);
      int n = 0;
      const double acc = labelAgreement(s.features[v].labels, truth, both, &n);
      std::printf("[features] subject %llu %-6s part accuracy %.2f %% of %d px\n",
                  static_cast<unsigned long long>(seed), s.features[v].view.c_str(), 100 * acc, n);
      // Measured over 24 subjects: front 97.7 %, back 97.7 %, sides 97.0 % (the near arm lies on
      // the torso there: placed from the front view, its outline found in the image; the far
      // leg shows only at the foot).
      const bool side = isSideRole(s.features[v].role);
      EXPECT_GT(acc, 0.95) << "subject " << seed << " " << s.features[v].view;
      if (side) {
        // The far foot shows in front of or behind the near one: labelled, and mostly right.
        const BodyPart far = s.features[v].role == ViewRole::kLeft ? BodyPart::kRightLeg
                                                                   : BodyPart::kLeftLeg;
        const cv::Mat est = s.features[v].labels == static_cast<uint8_t>(far);
        const cv::Mat tru = truth == static_cast<uint8_t>(far);
        const int labelled = cv::countNonZero(est & both);
        const int right = cv::countNonZero(est & tru & both);
        EXPECT_GT(labelled, 20) << "subject " << seed << " " << s.features[v].view;
        EXPECT_GT(right, 0.8 * labelled) << "subject " << seed << " " << s.features[v].view;
      }
      cv::Mat img = s.frame.views[v].render.colour.clone();
      drawFeatures(s.features[v], s.segs[v].chain, &img);
      cv::imwrite(outDir() + "/subject" + std::to_string(seed) + "_" + s.features[v].view + ".png",
                  img);
    }
  }
}

// Pixels of the truth's near arm and of the estimate's that disagree (one is the arm, the
// other not), within both masks, in side view v.
int nearArmDisagreement(const Scene& s, size_t v, const ViewFeatures& f) {
  const std::vector<std::string> segOf = segmentNames(s);
  const cv::Mat truth = truthParts(s.frame.views[v].render.labels, segOf, 0);
  const auto arm = static_cast<uint8_t>(f.role == ViewRole::kLeft ? BodyPart::kLeftArm
                                                                   : BodyPart::kRightArm);
  cv::Mat both;
  cv::bitwise_and(s.segs[v].mask != 0, s.frame.views[v].render.mask != 0, both);
  cv::Mat differ;
  cv::bitwise_xor(truth == arm, f.labels == arm, differ);
  return cv::countNonZero(differ & both);
}

// Calls compare(seed, scene, v, other[v]) for every side view v of the `realism` captures of
// `seeds`, with `other` the features detected with `options`.
template <typename F>
void forSideViews(std::initializer_list<uint64_t> seeds, const std::string& realism,
                  const FeatureOptions& options, F compare) {
  for (uint64_t seed : seeds) {
    const Scene& s = scene(seed, realism);
    std::vector<ViewFeatures> other;
    FeatureDetector(options).detect(s.views, &other);
    for (size_t v = 0; v < s.views.size(); ++v) {
      if (isSideRole(s.features[v].role)) compare(seed, s, v, other[v]);
    }
  }
}

// Side view v: pixels of the far leg that `f` labels as the far leg (right), and pixels of
// other parts it labels as the far leg (wrong).
struct FarLeg {
  int right = 0, wrong = 0;
};
FarLeg farLegAgreement(const Scene& s, size_t v, const ViewFeatures& f) {
  const cv::Mat truth = truthParts(s.frame.views[v].render.labels, segmentNames(s), 0);
  const auto far = static_cast<uint8_t>(f.role == ViewRole::kLeft ? BodyPart::kRightLeg
                                                                   : BodyPart::kLeftLeg);
  const cv::Mat in = (s.segs[v].mask != 0) & (s.frame.views[v].render.mask != 0);
  return {cv::countNonZero((truth == far) & (f.labels == far) & in),
          cv::countNonZero((truth != far) & (f.labels == far) & in)};
}

// Seen from the side and above, the far foot stands higher in the image than the near one;
// it is looked for in a band above the silhouette's lowest row. Contact shadows move that
// row down by pixels on a harsh screen, and with a band of 0.10 of the height the top of
// the far foot stuck out of it and went to the near leg (harsh subjects 405, 406, 409).
TEST(Studio, TheFarFootIsFoundAboveAShadowedSole) {
  FeatureOptions narrow;
  narrow.farFootBand = 0.10;
  int sumNow = 0, sumNarrow = 0, wrongNow = 0, wrongNarrow = 0;
  forSideViews({405, 406, 409}, "harsh", narrow,
               [&](uint64_t seed, const Scene& s, size_t v, const ViewFeatures& before) {
                 const FarLeg now = farLegAgreement(s, v, s.features[v]);
                 const FarLeg then = farLegAgreement(s, v, before);
                 std::printf("[features] subject %llu %-6s harsh: far leg %d px right, %d wrong; "
                             "with the band at 0.10 %d right, %d wrong\n",
                             static_cast<unsigned long long>(seed), s.features[v].view.c_str(),
                             now.right, now.wrong, then.right, then.wrong);
                 EXPECT_GE(now.right, then.right) << "subject " << seed << " " << s.features[v].view;
                 sumNow += now.right;
                 sumNarrow += then.right;
                 wrongNow += now.wrong;
                 wrongNarrow += then.wrong;
               });
  EXPECT_GE(sumNow, sumNarrow * 1.4);  // measured: 1369 against 775 px
  // What the wider band takes that is not the far foot stays small beside what it gains.
  EXPECT_LE(wrongNow - wrongNarrow, (sumNow - sumNarrow) / 4);
}

// The near arm lies on the torso in the side views, where the silhouette cannot show it; the
// colour image shows its outline. With the image, the arm's pixels agree much better with the
// truth than with the shape from the front view alone.
TEST(Studio, TheImageShowsTheNearArmsOutline) {
  for (uint64_t seed : {1, 2, 3}) {
    const Scene& s = scene(seed);
    std::vector<ViewSilhouette> blind = s.views;
    for (ViewSilhouette& v : blind) v.image = cv::Mat();
    std::vector<ViewFeatures> without;
    FeatureDetector().detect(blind, &without);
    for (size_t v = 0; v < s.views.size(); ++v) {
      if (!isSideRole(s.features[v].role)) {
        // Front and back views do not use the image.
        EXPECT_EQ(cv::countNonZero(s.features[v].labels != without[v].labels), 0);
        continue;
      }
      const int with = nearArmDisagreement(s, v, s.features[v]);
      const int alone = nearArmDisagreement(s, v, without[v]);
      std::printf("[features] subject %llu %-6s near arm: %d px wrong with the image, %d without\n",
                  static_cast<unsigned long long>(seed), s.features[v].view.c_str(), with, alone);
      EXPECT_LT(with, 0.7 * alone) << "subject " << seed << " " << s.features[v].view;
      EXPECT_EQ(s.features[v].reason, without[v].reason);
    }
  }
}

// With noise and blur (harsh realism) the sleeve's edge on a shirt of the same fabric is its
// shaded rim, darker than the torso beside it; a step the other way is as often noise or the
// shirt's own shading. Counting those at half (armEdgeBrighter) keeps the arm on its rim.
TEST(Studio, TheArmsShadedRimIsItsEdgeInNoise) {
  FeatureOptions alike;
  alike.armEdgeBrighter = 1;
  int sumRim = 0, sumAlike = 0;
  forSideViews({1, 2, 3}, "harsh", alike,
               [&](uint64_t seed, const Scene& s, size_t v, const ViewFeatures& either) {
                 const int rim = nearArmDisagreement(s, v, s.features[v]);
                 const int any = nearArmDisagreement(s, v, either);
                 std::printf("[features] subject %llu %-6s harsh, near arm: %d px wrong, %d with "
                             "steps alike\n",
                             static_cast<unsigned long long>(seed), s.features[v].view.c_str(),
                             rim, any);
                 // Measured: 155-297 px against 203-405 (one view of six lost 14 %).
                 EXPECT_LT(rim, 1.2 * any) << "subject " << seed << " " << s.features[v].view;
                 sumRim += rim;
                 sumAlike += any;
               });
  EXPECT_LT(sumRim, 0.8 * sumAlike);  // measured: 1282 against 1764 px
}

// The side view's near arm hangs below the body's column, which the axis through the front
// view places. On a round skull the top point's column is ill-defined: a pixel of noise above
// it moves it sideways by pixels. The column is the centre of the head's top rows instead, so
// such a bump moves neither it nor the arm; with the top point's own column
// (headCapDepth = 0) the arm follows the bump.
TEST(Studio, ABumpOnTheHeadDoesNotMoveTheSideViewsArm) {
  FeatureOptions topPoint;
  topPoint.headCapDepth = 0;
  for (uint64_t seed : {1, 2}) {
    const Scene& s = scene(seed);
    for (size_t v = 0; v < s.views.size(); ++v) {
      if (!isSideRole(s.features[v].role)) continue;
      // One pixel above the head, 5 px beside its top.
      std::vector<ViewSilhouette> bumped = s.views;
      ViewSilhouette& b = bumped[v];
      const cv::Point top(static_cast<int>(s.features[v].point(Landmark::kHeadTop).pixel.x),
                          static_cast<int>(s.features[v].point(Landmark::kHeadTop).pixel.y + 0.5));
      const int dx = 5;
      b.mask = s.views[v].mask.clone();
      for (int x = top.x; x <= top.x + dx; ++x) b.mask.at<uint8_t>(top.y, x) = 255;
      b.mask.at<uint8_t>(top.y - 1, top.x + dx) = 255;
      b.chain.clear();  // traced by the detector
      std::vector<ViewFeatures> cap, point;
      FeatureDetector().detect(bumped, &cap);
      FeatureDetector(topPoint).detect(bumped, &point);
      ASSERT_NE(cap[v].status, FeatureStatus::kBadInput) << cap[v].reason;
      EXPECT_EQ(cap[v].point(Landmark::kHeadTop).pixel.x, top.x + dx);  // the landmark moved
      EXPECT_NEAR(cap[v].bodyColumn, s.features[v].bodyColumn, 0.5);
      const int before = nearArmDisagreement(s, v, s.features[v]);
      const int withCap = nearArmDisagreement(s, v, cap[v]);
      const int withPoint = nearArmDisagreement(s, v, point[v]);
      std::printf("[features] subject %llu %-6s bumped head: near arm %d px wrong (%d before), "
                  "%d with the top point's column\n",
                  static_cast<unsigned long long>(seed), s.features[v].view.c_str(), withCap,
                  before, withPoint);
      // Measured: 70-98 px against 70-94 before (the head is a row taller) and 1218-1380
      // with the top point's column.
      EXPECT_LT(withCap, 1.3 * before) << "subject " << seed << " " << s.features[v].view;
      EXPECT_GT(withPoint, 4 * withCap) << "subject " << seed << " " << s.features[v].view;
    }
  }
}

// Pixels where the truth and the estimate disagree on leg against torso (one says a leg, the
// other the torso), within both masks, in view v.
int legTorsoDisagreement(const Scene& s, size_t v, const ViewFeatures& f) {
  const std::vector<std::string> segOf = segmentNames(s);
  const cv::Mat truth = truthParts(s.frame.views[v].render.labels, segOf, 0);
  auto leg = [](const cv::Mat& l) {
    return (l == static_cast<uint8_t>(BodyPart::kLeftLeg)) | (l == static_cast<uint8_t>(BodyPart::kRightLeg));
  };
  const auto torso = static_cast<uint8_t>(BodyPart::kTorso);
  cv::Mat both;
  cv::bitwise_and(s.segs[v].mask != 0, s.frame.views[v].render.mask != 0, both);
  const cv::Mat wrong = (leg(truth) & (f.labels == torso)) | ((truth == torso) & leg(f.labels));
  return cv::countNonZero(wrong & both);
}

// Front and back views: the legs begin along the thighs' top (a profile scaled by the hips'
// shape), which agrees with the truth far better than a level cut at the crotch does.
TEST(Studio, TheLegsBeginAtTheThighsTop) {
  FeatureOptions level;
  level.legTopScaleMin = level.legTopScaleMax = 0.01;  // the profile flattened to the crotch row
  int sumProfile = 0, sumCut = 0;
  for (uint64_t seed : {1, 2, 3}) {
    const Scene& s = scene(seed);
    std::vector<ViewFeatures> flat;
    FeatureDetector(level).detect(s.views, &flat);
    for (size_t v = 0; v < s.views.size(); ++v) {
      if (isSideRole(s.features[v].role)) continue;
      const int profile = legTorsoDisagreement(s, v, s.features[v]);
      const int cut = legTorsoDisagreement(s, v, flat[v]);
      std::printf("[features] subject %llu %-6s legs against torso: %d px wrong, %d with a level cut\n",
                  static_cast<unsigned long long>(seed), s.features[v].view.c_str(), profile, cut);
      // Measured: 63-620 px (0.4-3.6 % of the mask) against 511-1326 (the thighs' height
      // varies between people more than the hips' shape tells).
      EXPECT_LT(profile, 0.8 * cut) << "subject " << seed << " " << s.features[v].view;
      EXPECT_LT(profile, 0.045 * cv::countNonZero(s.segs[v].mask)) << "subject " << seed;
      sumProfile += profile;
      sumCut += cut;
    }
  }
  EXPECT_LT(sumProfile, 0.4 * sumCut);  // measured: 1579 against 5947 px
}

// A skirt or long coat hides the crotch. Its estimate, and the split between the legs down
// to the hem, lie on the body's centre (the mask's centroid column): not midway between the
// toe tips, which a foot turned out or forward moves sideways by pixels.
TEST(Studio, UnderASkirtTheLegsSplitAtTheBodysCentre) {
  for (uint64_t seed : {9, 10}) {
    const Scene& s = scene(seed);
    const std::vector<std::string> segOf = segmentNames(s);
    for (size_t v = 0; v < s.views.size(); ++v) {
      const ViewFeatures& f = s.features[v];
      if (isSideRole(f.role)) continue;
      ASSERT_NE(f.reason.find("flat hem"), std::string::npos) << "subject " << seed << ": " << f.reason;
      const FeaturePoint& crotch = f.point(Landmark::kCrotch);
      EXPECT_FALSE(crotch.found);
      const auto [t, seen] = truthOf(s, v, Landmark::kCrotch);
      (void)seen;  // hidden by the garment; its column is still the truth's
      const double dx = std::abs(crotch.pixel.x - t.x);
      // Pixels one leg's truth gives the other leg, within both masks.
      const cv::Mat truth = truthParts(s.frame.views[v].render.labels, segOf, 0);
      const auto l = static_cast<uint8_t>(BodyPart::kLeftLeg), r = static_cast<uint8_t>(BodyPart::kRightLeg);
      cv::Mat both;
      cv::bitwise_and(s.segs[v].mask != 0, s.frame.views[v].render.mask != 0, both);
      const cv::Mat swapped = ((truth == l) & (f.labels == r)) | ((truth == r) & (f.labels == l));
      const int wrong = cv::countNonZero(swapped & both);
      std::printf("[features] subject %llu %-6s skirt: crotch column %.1f px off, %d px of one "
                  "leg given to the other\n",
                  static_cast<unsigned long long>(seed), f.view.c_str(), dx, wrong);
      // Measured: 0.0 px and 52-115 px (between the toe tips: 0.5-2.5 px and 71-206 px).
      EXPECT_LT(dx, 1.0) << "subject " << seed << " " << f.view;
      EXPECT_LT(wrong, 0.006 * cv::countNonZero(s.segs[v].mask)) << "subject " << seed << " " << f.view;
    }
  }
}

// An image that does not fit the mask (wrong size, grey) is not used, and the reason says so;
// the features are those without an image.
TEST(BadInput, AnImageThatDoesNotFitIsNotUsed) {
  const Scene& s = scene(1);
  std::vector<ViewSilhouette> blind = s.views;
  for (ViewSilhouette& v : blind) v.image = cv::Mat();
  std::vector<ViewFeatures> without;
  FeatureDetector().detect(blind, &without);
  for (const cv::Mat& wrong :
       {cv::Mat(cv::Mat::zeros(240, 320, CV_8UC3)), cv::Mat(cv::Mat::zeros(480, 640, CV_8U))}) {
    std::vector<ViewSilhouette> views = s.views;
    for (ViewSilhouette& v : views) v.image = wrong;
    std::vector<ViewFeatures> got;
    FeatureDetector().detect(views, &got);
    for (size_t v = 0; v < got.size(); ++v) {
      EXPECT_NE(got[v].reason.find("not an 8-bit BGR image of the mask's size"), std::string::npos)
          << got[v].reason;
      EXPECT_EQ(cv::countNonZero(got[v].labels != without[v].labels), 0) << got[v].view;
    }
  }
}

// Every pixel of the person has a part, nothing outside; the spans cover the chain once.
TEST(Studio, LabelsAndSpansAreConsistent) {
  const Scene& s = scene(2);
  for (size_t v = 0; v < s.views.size(); ++v) {
    const ViewFeatures& f = s.features[v];
    ASSERT_EQ(f.labels.size(), s.segs[v].mask.size());
    int area = 0;
    for (int p = 1; p < kBodyPartCount; ++p) area += f.partArea[static_cast<size_t>(p)];
    EXPECT_EQ(area, cv::countNonZero(f.labels));
    EXPECT_EQ(cv::countNonZero(f.labels & (s.segs[v].mask == 0)), 0);
    ASSERT_FALSE(f.spans.empty());
    EXPECT_EQ(f.spans.front().begin, 0);
    EXPECT_EQ(f.spans.back().end, static_cast<int>(s.segs[v].chain.size()));
    for (size_t i = 0; i < f.spans.size(); ++i) {
      EXPECT_LT(f.spans[i].begin, f.spans[i].end);
      EXPECT_NE(f.spans[i].part, BodyPart::kNone);
      if (i) {
        EXPECT_EQ(f.spans[i].begin, f.spans[i - 1].end);
      }
    }
    for (Landmark l : f.reported) {
      const FeaturePoint& p = f.point(l);
      if (p.chainIndex >= 0) {
        const cv::Point c = s.segs[v].chain[static_cast<size_t>(p.chainIndex)];
        EXPECT_LT(std::hypot(c.x - p.pixel.x, c.y - p.pixel.y), 1.0) << toString(l);
      }
    }
  }
}

// The subject's left is on the image's right in the front view and on its left in the back
// view: mirrored, the back view's points land on the front view's.
TEST(Studio, LeftAndRightAgreeBetweenFrontAndMirroredBack) {
  for (uint64_t seed : {1, 4}) {
    const Scene& s = scene(seed);
    const ViewFeatures& front = s.features[0];
    const ViewFeatures& back = s.features[2];
    ASSERT_EQ(front.role, ViewRole::kFront);
    ASSERT_EQ(back.role, ViewRole::kBack);
    const double w = front.labels.cols - 1;
    EXPECT_GT(front.point(Landmark::kLeftHandTip).pixel.x, front.point(Landmark::kRightHandTip).pixel.x);
    EXPECT_LT(back.point(Landmark::kLeftHandTip).pixel.x, back.point(Landmark::kRightHandTip).pixel.x);
    for (Landmark l : {Landmark::kLeftHandTip, Landmark::kRightHandTip, Landmark::kLeftArmpit,
                       Landmark::kRightArmpit}) {
      EXPECT_NEAR(w - back.point(l).pixel.x, front.point(l).pixel.x, 6.0) << toString(l);
      EXPECT_NEAR(back.point(l).pixel.y, front.point(l).pixel.y, 6.0) << toString(l);
    }
    // The left arm's pixels lie on the image's right in the front view, left in the back.
    auto meanX = [](const ViewFeatures& f, BodyPart p) {
      const cv::Moments m = cv::moments(f.labels == static_cast<uint8_t>(p), true);
      return m.m10 / std::max(m.m00, 1.0);
    };
    EXPECT_GT(meanX(front, BodyPart::kLeftArm), meanX(front, BodyPart::kRightArm));
    EXPECT_LT(meanX(back, BodyPart::kLeftArm), meanX(back, BodyPart::kRightArm));
    EXPECT_GT(meanX(front, BodyPart::kLeftLeg), meanX(front, BodyPart::kRightLeg));
    EXPECT_LT(meanX(back, BodyPart::kLeftLeg), meanX(back, BodyPart::kRightLeg));
  }
}

// Side views: the part limits are the rows where the front view's body heights project.
TEST(Studio, SideViewLimitsAgreeWithTheFrontView) {
  const Scene& s = scene(3);
  for (size_t v : {size_t{1}, size_t{3}}) {
    const ViewFeatures& f = s.features[v];
    ASSERT_TRUE(isSideRole(f.role));
    EXPECT_FALSE(f.flags & kFeatureNoReference) << f.reason;
    const auto [pl, a] = truthOf(s, v, Landmark::kLeftArmpit);
    const auto [pr, b] = truthOf(s, v, Landmark::kRightArmpit);
    const auto [pc, c] = truthOf(s, v, Landmark::kCrotch);
    (void)a;
    (void)b;
    (void)c;
    EXPECT_NEAR(f.limits.armpitY, 0.5 * (pl.y + pr.y), 3.0) << f.view;
    EXPECT_NEAR(f.limits.crotchY, pc.y, 3.0) << f.view;
    EXPECT_LT(f.limits.headTopY, f.limits.neckY);
    EXPECT_LT(f.limits.neckY, f.limits.armpitY);
    EXPECT_LT(f.limits.armpitY, f.limits.crotchY);
    EXPECT_LT(f.limits.crotchY, f.limits.soleY);
  }
  // Alone, a side view falls back to proportions and says so.
  ViewFeatures alone;
  FeatureDetector().detectView(s.views[1], &alone);
  EXPECT_TRUE(alone.flags & kFeatureNoReference);
  EXPECT_EQ(alone.status, FeatureStatus::kPartial);
  EXPECT_NE(alone.reason.find("proportions"), std::string::npos);
}

TEST(Studio, SameInputSameOutput) {
  const Scene& s = scene(5);
  std::vector<ViewFeatures> again;
  FeatureDetector().detect(s.views, &again);
  for (size_t v = 0; v < again.size(); ++v) {
    EXPECT_EQ(cv::countNonZero(again[v].labels != s.features[v].labels), 0);
    for (int k = 0; k < kLandmarkCount; ++k) {
      EXPECT_EQ(again[v].points[static_cast<size_t>(k)].pixel,
                s.features[v].points[static_cast<size_t>(k)].pixel);
    }
  }
}

// ---- bad input: a synthetic person drawn from thick strokes ----------------------------

struct Figure {
  double armAngleDeg = 40;  // from the body's side; 0 = arms on the torso
  int feetGapPx = 60;       // between the feet; 0 = legs together
  int dx = 0, dy = 0;       // shift
  int liftPx = 0;           // the image-right foot off the ground by this much (a step)
};

cv::Mat drawFigure(const Figure& g, cv::Size size = {640, 480}) {
  cv::Mat m = cv::Mat::zeros(size, CV_8U);
  const cv::Point o(320 + g.dx, g.dy);
  const auto P = [&](int x, int y) { return o + cv::Point(x, y); };
  cv::ellipse(m, P(0, 175), {16, 20}, 0, 0, 360, 255, cv::FILLED);          // head
  cv::rectangle(m, P(-7, 190), P(7, 205), 255, cv::FILLED);                  // neck
  cv::fillConvexPoly(m, std::vector<cv::Point>{P(-38, 205), P(38, 205), P(30, 320), P(-30, 320)},
                     255);                                                   // torso
  const double a = g.armAngleDeg * M_PI / 180.0;
  for (int side : {-1, 1}) {
    const cv::Point sh = P(side * 33, 214);
    const cv::Point hand = sh + cv::Point(static_cast<int>(side * std::sin(a) * 125),
                                          static_cast<int>(std::cos(a) * 125));
    cv::line(m, sh, hand, 255, 16);                                          // arm
    const int hip = side * 16, foot = side * g.feetGapPx / 2 + side * 10;
    cv::line(m, P(hip, 318), P(foot, 460 - (side > 0 ? g.liftPx : 0)), 255, 22);  // leg
  }
  return m;
}

ViewSilhouette silhouetteOf(const cv::Mat& mask, ViewRole role = ViewRole::kFront) {
  ViewSilhouette v;
  v.view = toString(role);
  v.role = role;
  v.mask = mask;
  return v;
}

TEST(BadInput, TheCapturePoseFigureIsOk) {
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure({})), &f);
  EXPECT_EQ(f.status, FeatureStatus::kOk) << f.reason;
  EXPECT_EQ(f.reason, "ok");
  for (Landmark l : f.reported) EXPECT_TRUE(f.point(l).found) << toString(l);
}

TEST(BadInput, ArmsDownGiveAnEstimatedArmpitAndAReason) {
  Figure g;
  g.armAngleDeg = 0;
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure(g)), &f);
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  EXPECT_TRUE(f.flags & kFeatureNoArmpitGap) << f.reason;
  EXPECT_FALSE(f.point(Landmark::kLeftArmpit).found);
  EXPECT_GT(f.point(Landmark::kLeftArmpit).confidence, 0);
  EXPECT_LT(f.point(Landmark::kLeftArmpit).confidence, 0.5);
  EXPECT_NE(f.reason.find("40 degrees"), std::string::npos) << f.reason;
}

// Arms level (a T-pose) or at 60 degrees: the hand is not below the gap's top, yet the gap is
// plain. The armpits are found (under the hand-to-foot chord), not estimated with a wrong
// "no gap" diagnosis 50 px out along the arms.
TEST(BadInput, ArmsLevelOrAtSixtyDegreesHaveTheirArmpitsFound) {
  for (double angle : {60.0, 90.0}) {
    Figure g;
    g.armAngleDeg = angle;
    ViewFeatures f;
    FeatureDetector().detectView(silhouetteOf(drawFigure(g)), &f);
    EXPECT_EQ(f.status, FeatureStatus::kOk) << angle << ": " << f.reason;
    EXPECT_FALSE(f.flags & kFeatureNoArmpitGap) << angle << ": " << f.reason;
    for (Landmark l : {Landmark::kLeftArmpit, Landmark::kRightArmpit}) {
      const FeaturePoint& p = f.point(l);
      EXPECT_TRUE(p.found) << angle << " " << toString(l);
      // The figure's armpits: where the arm (16 px wide, from (+-33, 214)) leaves the torso.
      EXPECT_NEAR(std::abs(p.pixel.x - 320), 30, 8) << angle << " " << toString(l);
      EXPECT_NEAR(p.pixel.y, 222, 10) << angle << " " << toString(l);
    }
  }
}

// The same on a rendered person the detector was not tuned on (held-out subject 612): the
// arm-raise motion's frame 20 has both arms level. Armpits were 48-50 px off.
TEST(Studio, ATPosesArmpitsAreFoundOnAHeldOutSubject) {
  const Scene& s = scene(612, "studio", "arm-raise", 20);
  for (size_t v = 0; v < s.views.size(); ++v) {
    const ViewFeatures& f = s.features[v];
    if (f.role != ViewRole::kFront && f.role != ViewRole::kBack) continue;
    EXPECT_FALSE(f.flags & kFeatureNoArmpitGap) << f.view << ": " << f.reason;
    for (Landmark l : {Landmark::kLeftArmpit, Landmark::kRightArmpit}) {
      const double e = errorOf(s, v, l);
      if (e < 0) continue;
      EXPECT_LT(e, 6.0) << f.view << " " << toString(l);
      std::printf("[features] T-pose %s %s: %.1f px\n", f.view.c_str(), toString(l), e);
    }
  }
}

TEST(BadInput, RaisedArmsAreSaidToBeRaised) {
  Figure g;
  g.armAngleDeg = 150;  // hands above the shoulders
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure(g)), &f);
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  EXPECT_NE(f.reason.find("raised"), std::string::npos) << f.reason;
}

TEST(BadInput, AFootOffTheGroundIsTheLowestPointOfItsLeg) {
  Figure g;
  g.liftPx = 45;
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure(g)), &f);
  // Front view: the subject's left foot is on the image's right, the lifted one.
  const FeaturePoint& lifted = f.point(Landmark::kLeftFoot);
  const FeaturePoint& standing = f.point(Landmark::kRightFoot);
  EXPECT_TRUE(lifted.found && standing.found) << f.reason;
  EXPECT_NEAR(lifted.pixel.y, 460 - 45 + 11, 3) << f.reason;
  EXPECT_NEAR(standing.pixel.y, 460 + 11, 3) << f.reason;
  EXPECT_GT(lifted.pixel.x, 320);
  EXPECT_NE(f.reason.find("off the ground"), std::string::npos) << f.reason;
  EXPECT_TRUE(f.point(Landmark::kCrotch).found) << f.reason;
}

TEST(BadInput, ASideViewOfAStrideIsSaidToBeOne) {
  // Seen from the side, legs apart along the floor: not the capture pose.
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure({}), ViewRole::kLeft), &f);
  EXPECT_TRUE(f.flags & kFeatureStride) << f.reason;
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  EXPECT_NE(f.reason.find("front to back"), std::string::npos) << f.reason;
  // Legs one over the other: no stride.
  Figure together;
  together.feetGapPx = 0;
  FeatureDetector().detectView(silhouetteOf(drawFigure(together), ViewRole::kLeft), &f);
  EXPECT_FALSE(f.flags & kFeatureStride) << f.reason;
}

TEST(BadInput, LegsTogetherGiveAnEstimatedCrotchAndAReason) {
  Figure g;
  g.feetGapPx = -30;  // the strokes overlap: one leg blob
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure(g)), &f);
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  EXPECT_TRUE(f.flags & kFeatureNoCrotchGap) << f.reason;
  EXPECT_FALSE(f.point(Landmark::kCrotch).found);
  EXPECT_NE(f.reason.find("feet apart"), std::string::npos) << f.reason;
}

TEST(BadInput, APersonCutByTheBorderIsFlagged) {
  Figure g;
  g.dy = -170;  // the head leaves the top of the image
  ViewFeatures f;
  FeatureDetector().detectView(silhouetteOf(drawFigure(g)), &f);
  EXPECT_TRUE(f.flags & kFeatureCutByBorder) << f.reason;
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  EXPECT_FALSE(f.point(Landmark::kHeadTop).found);
  EXPECT_NE(f.reason.find("border"), std::string::npos);
}

TEST(BadInput, NoPersonEmptyMaskAndGarbage) {
  FeatureDetector d;
  ViewFeatures f;
  ViewSilhouette none = silhouetteOf(cv::Mat::zeros(480, 640, CV_8U));
  none.hasPerson = false;
  none.segmenterReason = "nothing large enough in front of the key";
  d.detectView(none, &f);
  EXPECT_EQ(f.status, FeatureStatus::kNoPerson);
  EXPECT_NE(f.reason.find("nothing large enough"), std::string::npos);

  d.detectView(silhouetteOf(cv::Mat::zeros(480, 640, CV_8U)), &f);
  EXPECT_EQ(f.status, FeatureStatus::kNoPerson);

  d.detectView(silhouetteOf(cv::Mat()), &f);
  EXPECT_EQ(f.status, FeatureStatus::kBadInput);

  d.detectView(silhouetteOf(cv::Mat::zeros(480, 640, CV_32F)), &f);
  EXPECT_EQ(f.status, FeatureStatus::kBadInput);

  // A tiny blob: too small to be a person.
  cv::Mat small = cv::Mat::zeros(480, 640, CV_8U);
  cv::rectangle(small, {300, 300}, {310, 320}, 255, cv::FILLED);
  d.detectView(silhouetteOf(small), &f);
  EXPECT_EQ(f.status, FeatureStatus::kNoPerson);
  EXPECT_NE(f.reason.find("too small"), std::string::npos);

  // A box, a disc, random blobs: no person shape, never a crash, a reason.
  cv::Mat box = cv::Mat::zeros(480, 640, CV_8U);
  cv::rectangle(box, {200, 100}, {440, 400}, 255, cv::FILLED);
  d.detectView(silhouetteOf(box), &f);
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  EXPECT_NE(f.reason, "ok");
  cv::Mat disc = cv::Mat::zeros(480, 640, CV_8U);
  cv::circle(disc, {320, 240}, 150, 255, cv::FILLED);
  d.detectView(silhouetteOf(disc), &f);
  EXPECT_EQ(f.status, FeatureStatus::kPartial);
  cv::RNG rng(7);
  for (int k = 0; k < 200; ++k) {
    cv::Mat noise = cv::Mat::zeros(240, 320, CV_8U);
    for (int i = 0; i < 12; ++i) {
      cv::circle(noise, {rng.uniform(0, 320), rng.uniform(0, 240)}, rng.uniform(2, 60), 255,
                 cv::FILLED);
    }
    d.detectView(silhouetteOf(noise, k % 2 ? ViewRole::kBack : ViewRole::kLeft), &f);
    EXPECT_TRUE(f.status == FeatureStatus::kPartial || f.status == FeatureStatus::kOk ||
                f.status == FeatureStatus::kNoPerson)
        << toString(f.status);
    EXPECT_FALSE(f.reason.empty());
  }
}

TEST(BadInput, AChainThatDoesNotBelongToTheMask) {
  ViewSilhouette v = silhouetteOf(drawFigure({}));
  v.chain = {{5, 5}, {6, 5}, {6, 6}};
  ViewFeatures f;
  FeatureDetector().detectView(v, &f);
  EXPECT_EQ(f.status, FeatureStatus::kBadInput);
  EXPECT_NE(f.reason.find("do not belong together"), std::string::npos) << f.reason;
  v.chain = {{320, 300}, {330, 300}};
  FeatureDetector().detectView(v, &f);
  EXPECT_EQ(f.status, FeatureStatus::kBadInput);
}

TEST(BadInput, SeveralBlobsArePassedOn) {
  ViewSilhouette v = silhouetteOf(drawFigure({}));
  v.severalBlobs = true;
  ViewFeatures f;
  FeatureDetector().detectView(v, &f);
  EXPECT_TRUE(f.flags & kFeatureSeveralBlobs);
  EXPECT_NE(f.reason.find("largest"), std::string::npos);
}

TEST(BadInput, KeyColouredClothesArePassedOn) {
  ViewSilhouette v = silhouetteOf(drawFigure({}));
  v.keyColouredClothes = true;
  ViewFeatures f;
  FeatureDetector().detectView(v, &f);
  EXPECT_TRUE(f.flags & kFeatureKeyColouredClothes);
  EXPECT_EQ(f.status, FeatureStatus::kOk) << f.reason;  // a doubt about the outline only
  EXPECT_NE(f.reason.find("key's colour"), std::string::npos) << f.reason;
}

TEST(BadInput, APersonInPiecesIsPartialAndSaysWhy) {
  ViewSilhouette v = silhouetteOf(drawFigure({}));
  v.cameApart = true;
  v.keyColouredClothes = true;
  ViewFeatures f;
  FeatureDetector().detectView(v, &f);
  EXPECT_TRUE(f.flags & kFeatureInPieces);
  EXPECT_FALSE(f.flags & kFeatureSeveralBlobs);  // not "a second person"
  EXPECT_EQ(f.status, FeatureStatus::kPartial) << f.reason;
  EXPECT_NE(f.reason.find("fell into pieces"), std::string::npos) << f.reason;
  EXPECT_EQ(f.reason.find("second person"), std::string::npos) << f.reason;
}

// The evaluation over a capture folder written by the studio: the report holds every table
// and the numbers are those of a working pipeline.
TEST(Evaluation, CaptureFolderReport) {
  const std::string dir = (fs::path(outDir()) / "eval_capture").string();
  fs::remove_all(dir);
  StudioOptions o;
  o.subjectSeed = 7;
  auto st = Studio::create(o);
  ASSERT_TRUE(st.isOk());
  ASSERT_TRUE(writeStudioCapture(**st, dir).isOk());
  SegmentationEvalOptions eo;
  eo.overlayDir = dir + "_overlays";
  auto r = evaluateCapture(dir, eo);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  ASSERT_EQ(r->size(), 4u);
  for (const auto& e : *r) {
    EXPECT_TRUE(e.hasTruth);
    EXPECT_GT(e.iou, 0.98) << e.view;
    EXPECT_GT(e.partAccuracy, 0.85) << e.view;
    EXPECT_TRUE(fs::exists(eo.overlayDir + "/eval_capture_" + e.view + "_000000.png"));
  }
  const std::string text = formatEvaluation(*r);
  std::printf("%s\n", text.c_str());
  for (const char* k : {"Segmentation", "Landmarks", "Parts", "Targets", "head_top", "crotch"}) {
    EXPECT_NE(text.find(k), std::string::npos) << k;
  }
  EXPECT_NE(evaluationJsonLines(*r).find("\"part_accuracy\""), std::string::npos);

  // A capture made outside the studio has no ground truth: detection only.
  const std::string plain = dir + "_plain";
  fs::remove_all(plain);
  fs::copy(dir, plain, fs::copy_options::recursive);
  fs::remove_all(plain + "/groundtruth");
  auto p = evaluateCapture(plain, SegmentationEvalOptions{});
  ASSERT_TRUE(p.isOk()) << p.status().toString();
  ASSERT_EQ(p->size(), 4u);
  for (const auto& e : *p) {
    EXPECT_FALSE(e.hasTruth);
    EXPECT_EQ(e.featureStatus, FeatureStatus::kOk) << e.reason;
  }
  EXPECT_NE(formatEvaluation(*p).find("(no ground truth)"), std::string::npos);
  EXPECT_FALSE(evaluationMeetsTargets(*p));

  // Masks alone (hand-made, or another renderer's): IoU and boundary are scored, the other
  // layers are skipped and the report says so.
  const std::string masksOnly = dir + "_masks";
  fs::remove_all(masksOnly);
  fs::copy(dir, masksOnly, fs::copy_options::recursive);
  fs::remove(masksOnly + "/groundtruth/labels.json");
  for (const auto& e : *r) {
    fs::remove_all(masksOnly + "/groundtruth/" + e.view + "/labels");
    fs::remove_all(masksOnly + "/groundtruth/" + e.view + "/landmarks");
  }
  auto m = evaluateCapture(masksOnly, SegmentationEvalOptions{});
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  ASSERT_EQ(m->size(), 4u);
  for (size_t i = 0; i < m->size(); ++i) {
    const auto& e = (*m)[i];
    EXPECT_TRUE(e.hasTruth) << e.view;
    EXPECT_FALSE(e.hasParts);
    EXPECT_FALSE(e.hasLandmarks);
    EXPECT_DOUBLE_EQ(e.iou, (*r)[i].iou) << e.view;  // the same masks, the same score
    EXPECT_EQ(e.partPixels, 0);
    for (bool evaluated : e.evaluated) EXPECT_FALSE(evaluated);
  }
  const std::string maskText = formatEvaluation(*m);
  EXPECT_NE(maskText.find("masks in 4 of 4; no part labels (skipped); no landmarks (skipped)"),
            std::string::npos)
      << maskText;
  EXPECT_NE(maskText.find("IoU >= 0.99"), std::string::npos) << maskText;
  EXPECT_EQ(evaluationJsonLines(*m).find("\"part_accuracy\""), std::string::npos);
  // One layer's file present but broken is an error naming it, not a skip.
  {
    std::ofstream broken(groundTruthPath(masksOnly, (*m)[0].view, "mask", 0));
    broken << "not a png";
  }
  auto b = evaluateCapture(masksOnly, SegmentationEvalOptions{});
  ASSERT_FALSE(b.isOk());
  EXPECT_NE(b.status().message().find("cannot be decoded"), std::string::npos)
      << b.status().message();

  // Not a capture folder: a clear error.
  auto bad = evaluateCapture(outDir() + "/no_such_capture", eo);
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.status().message().find("no_such_capture"), std::string::npos);
}

}  // namespace
}  // namespace modelcap
