// The feature-detector node's logic (no sockets): frame sets, message contents, parameters and
// every bad input giving a status and a reason.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "feature_test_util.hpp"
#include "modelcap/feature_detector/feature_detector_node.hpp"
#include "modelcap/graph/params.hpp"

namespace modelcap {
namespace {

using fdtest::imageOf;
using fdtest::silhouetteOf;
using fdtest::studioSet;
using Out = FeatureDetectorLogic::Output;

FeatureDetectorLogic makeLogic(const FeatureDetectorNodeOptions& o = {}, bool calibrate = true) {
  auto l = FeatureDetectorLogic::create(o);
  MC_CHECK(l.isOk(), l.status().message().c_str());
  if (calibrate) {
    const auto& s = studioSet();
    for (size_t i = 0; i < s.views.size(); ++i) l->onCalibration(s.views[i], s.calibrations[i]);
  }
  return std::move(*l);
}

// Feeds the camera images of frame set `seq` (all four views); they complete no set here.
void feedImages(FeatureDetectorLogic& logic, uint64_t seq) {
  for (size_t i = 0; i < studioSet().views.size(); ++i) {
    EXPECT_TRUE(logic.onImage(studioSet().views[i], imageOf(i, seq)).empty());
  }
}

// The options of the tests of the sets' mechanics, which feed silhouettes alone.
FeatureDetectorNodeOptions silhouettesOnly() {
  FeatureDetectorNodeOptions o;
  o.useImages = false;
  return o;
}

// Feeds frame set `seq` (all four views: images, then silhouettes) and returns what came out.
std::vector<Out> feedSet(FeatureDetectorLogic& logic, uint64_t seq) {
  feedImages(logic, seq);
  std::vector<Out> all;
  for (size_t i = 0; i < studioSet().views.size(); ++i) {
    auto out = logic.onSilhouette(studioSet().views[i], silhouetteOf(i, seq));
    for (auto& o : out) all.push_back(std::move(o));
  }
  return all;
}

const msgs::BodyFeatures::Feature* featureNamed(const msgs::BodyFeatures& m,
                                                const std::string& name) {
  for (const auto& f : m.features())
    if (f.name() == name) return &f;
  return nullptr;
}

bool detected(const msgs::BodyFeatures& m) {
  return m.status() == msgs::BodyFeatures::STATUS_OK ||
         m.status() == msgs::BodyFeatures::STATUS_PARTIAL;
}

TEST(FeatureDetectorNode, TheStudioSetGivesOneMessagePerViewOnItsLastSilhouette) {
  FeatureDetectorLogic logic = makeLogic();
  const auto& s = studioSet();
  feedImages(logic, 7);
  for (size_t i = 0; i + 1 < s.views.size(); ++i) {
    EXPECT_TRUE(logic.onSilhouette(s.views[i], silhouetteOf(i, 7)).empty());
  }
  EXPECT_EQ(logic.pendingSets(), 1u);
  auto out = logic.onSilhouette(s.views.back(), silhouetteOf(s.views.size() - 1, 7));
  EXPECT_EQ(logic.pendingSets(), 0u);
  ASSERT_EQ(out.size(), s.views.size());
  const char* roles[] = {"front", "left", "back", "right"};
  for (size_t i = 0; i < out.size(); ++i) {
    const msgs::BodyFeatures& m = out[i].features;
    SCOPED_TRACE(s.views[i]);
    EXPECT_EQ(out[i].viewIndex, i);
    EXPECT_EQ(m.header().seq(), 7u);
    EXPECT_EQ(m.header().stamp_ns(), 7 * 40'000'000LL);
    EXPECT_EQ(m.header().frame_id(), s.views[i]);
    EXPECT_EQ(m.width(), 640u);
    EXPECT_EQ(m.height(), 480u);
    EXPECT_EQ(m.view_role(), roles[i]);
    EXPECT_TRUE(detected(m)) << msgs::BodyFeatures::Status_Name(m.status()) << ": " << m.reason();
    EXPECT_FALSE(m.reason().empty());
    // The side views are aligned with the front view, not estimated from proportions.
    EXPECT_EQ(m.flags() & msgs::BodyFeatures::FLAG_NO_REFERENCE, 0u) << m.reason();

    // Features: the role's landmarks, named as in the ground truth.
    auto role = parseViewRole(roles[i]);
    ASSERT_TRUE(role.isOk());
    const auto want = landmarksOf(*role);
    ASSERT_EQ(m.features_size(), static_cast<int>(want.size()));
    for (size_t k = 0; k < want.size(); ++k)
      EXPECT_EQ(m.features(int(k)).name(), toString(want[k]));

    // Labels: an 8-bit image of parts on the silhouette, areas matching.
    auto labels = decodeBodyFeaturesLabels(m);
    ASSERT_TRUE(labels.isOk()) << labels.status().message();
    ASSERT_FALSE(labels->empty());
    auto mask = decodeSilhouetteMask(s.silhouettes[i]);
    ASSERT_TRUE(mask.isOk());
    EXPECT_EQ(cv::countNonZero(*labels), cv::countNonZero(*mask));
    ASSERT_EQ(m.part_area_size(), kBodyPartCount);
    for (int p = 1; p < kBodyPartCount; ++p) {
      EXPECT_EQ(static_cast<int>(m.part_area(p)), cv::countNonZero(*labels == p)) << p;
    }

    // Spans cover the silhouette's chain once, in order.
    auto chain = decodeSilhouetteChain(s.silhouettes[i]);
    ASSERT_TRUE(chain.isOk());
    EXPECT_EQ(m.chain_length(), chain->size());
    ASSERT_GT(m.spans_size(), 0);
    EXPECT_EQ(m.spans(0).begin(), 0u);
    for (int k = 1; k < m.spans_size(); ++k) EXPECT_EQ(m.spans(k).begin(), m.spans(k - 1).end());
    EXPECT_EQ(m.spans(m.spans_size() - 1).end(), m.chain_length());
    for (const auto& f : m.features()) {
      EXPECT_LT(f.chain_index(), static_cast<int>(m.chain_length())) << f.name();
    }

    // Limits run down the body.
    EXPECT_LT(m.head_top_y(), m.neck_y());
    EXPECT_LT(m.neck_y(), m.armpit_y());
    EXPECT_LT(m.armpit_y(), m.crotch_y());
    EXPECT_LT(m.crotch_y(), m.sole_y());
  }
}

TEST(FeatureDetectorNode, HeadTopAndFeetAreNearTheGroundTruth) {
  FeatureDetectorLogic logic = makeLogic();
  const auto out = feedSet(logic, 1);
  const auto& s = studioSet();
  ASSERT_EQ(out.size(), s.views.size());
  for (size_t i = 0; i < out.size(); ++i) {
    SCOPED_TRACE(s.views[i]);
    const msgs::BodyFeatures& m = out[i].features;
    const auto* head = featureNamed(m, "head_top");
    ASSERT_NE(head, nullptr);
    for (size_t k = 0; k < s.landmarkNames.size(); ++k) {
      if (s.landmarkNames[k] != "head_top") continue;
      const auto& t = s.truthLandmarks[i][k].pixel;
      // The ground-truth point is on the surface, the detected one on the outline.
      EXPECT_NEAR(head->x(), t.x(), 8.0);
      EXPECT_NEAR(head->y(), t.y(), 8.0);
    }
  }
}

TEST(FeatureDetectorNode, OutputIsAFunctionOfTheInput) {
  FeatureDetectorLogic a = makeLogic(), b = makeLogic();
  const auto x = feedSet(a, 3), y = feedSet(b, 3);
  ASSERT_EQ(x.size(), y.size());
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(x[i].features.SerializeAsString(), y[i].features.SerializeAsString());
  }
}

TEST(FeatureDetectorNode, AnIncompleteSetIsDetectedWhenPendingSetsNewerOnesStarted) {
  FeatureDetectorNodeOptions o = silhouettesOnly();
  o.pendingSets = 2;
  FeatureDetectorLogic logic = makeLogic(o);
  EXPECT_TRUE(logic.onSilhouette("front", silhouetteOf(0, 1)).empty());
  EXPECT_TRUE(logic.onSilhouette("back", silhouetteOf(2, 1)).empty());
  EXPECT_TRUE(logic.onSilhouette("front", silhouetteOf(0, 2)).empty());
  EXPECT_EQ(logic.pendingSets(), 2u);
  // Set 3 starts: set 1 has two newer sets and is detected with front and back.
  auto out = logic.onSilhouette("front", silhouetteOf(0, 3));
  EXPECT_EQ(logic.pendingSets(), 2u);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].viewIndex, 0u);
  EXPECT_EQ(out[1].viewIndex, 2u);
  for (const auto& x : out) {
    EXPECT_EQ(x.features.header().seq(), 1u);
    EXPECT_TRUE(detected(x.features)) << x.features.reason();
    EXPECT_NE(x.features.reason().find("incomplete"), std::string::npos) << x.features.reason();
    EXPECT_NE(x.features.reason().find("left, right"), std::string::npos) << x.features.reason();
  }
  // A latecomer of set 1 is detected on its own at once, without a reference view.
  auto late = logic.onSilhouette("left", silhouetteOf(1, 1));
  ASSERT_EQ(late.size(), 1u);
  EXPECT_EQ(late[0].viewIndex, 1u);
  EXPECT_TRUE(detected(late[0].features)) << late[0].features.reason();
  EXPECT_NE(late[0].features.flags() & msgs::BodyFeatures::FLAG_NO_REFERENCE, 0u);
  EXPECT_NE(late[0].features.reason().find("came after"), std::string::npos);
  // The pending sets complete normally.
  std::vector<Out> rest;
  for (uint64_t seq : {2, 3}) {
    for (size_t i = 1; i < 4; ++i) {
      auto more = logic.onSilhouette(studioSet().views[i], silhouetteOf(i, seq));
      rest.insert(rest.end(), more.begin(), more.end());
    }
  }
  ASSERT_EQ(rest.size(), 8u);
  for (const auto& x : rest) EXPECT_EQ(x.features.reason().find("incomplete"), std::string::npos);
  EXPECT_EQ(logic.pendingSets(), 0u);
}

TEST(FeatureDetectorNode, ThePendingSetsStayBoundedWhenAViewNeverComes) {
  FeatureDetectorNodeOptions o = silhouettesOnly();
  o.pendingSets = 3;
  FeatureDetectorLogic logic = makeLogic(o);
  size_t published = 0;
  for (uint64_t seq = 0; seq < 20; ++seq) {
    for (size_t i = 0; i < 3; ++i) {  // never "right"
      published += logic.onSilhouette(studioSet().views[i], silhouetteOf(i, seq)).size();
      EXPECT_LE(logic.pendingSets(), 3u);
    }
  }
  EXPECT_EQ(published, 17u * 3);
  EXPECT_EQ(logic.flush().size(), 3u * 3);
  EXPECT_EQ(logic.pendingSets(), 0u);
}

TEST(FeatureDetectorNode, ASecondSilhouetteOfAViewInASetIsDetectedOnItsOwn) {
  FeatureDetectorLogic logic = makeLogic();
  EXPECT_TRUE(logic.onSilhouette("front", silhouetteOf(0, 5)).empty());
  auto dup = logic.onSilhouette("front", silhouetteOf(0, 5));
  ASSERT_EQ(dup.size(), 1u);
  EXPECT_NE(dup[0].features.reason().find("second silhouette"), std::string::npos);
  EXPECT_EQ(logic.pendingSets(), 1u);
}

TEST(FeatureDetectorNode, AViewOutsideViewsGivesNothing) {
  FeatureDetectorLogic logic = makeLogic();
  EXPECT_TRUE(logic.onSilhouette("top", silhouetteOf(0, 1)).empty());
  EXPECT_EQ(logic.pendingSets(), 0u);
}

// Runs one set where view 0 (front) gets `front` instead of its silhouette, then a good set,
// and checks the bad view's status and reason, that the other views still came out and that
// the next set is fine.
void expectBadFront(const msgs::Silhouette& front, msgs::BodyFeatures::Status want,
                    const std::string& reasonHas) {
  FeatureDetectorLogic logic = makeLogic();
  feedImages(logic, front.header().seq());
  std::vector<Out> out = logic.onSilhouette("front", front);
  for (size_t i = 1; i < 4; ++i) {
    auto more = logic.onSilhouette(studioSet().views[i], silhouetteOf(i, front.header().seq()));
    out.insert(out.end(), more.begin(), more.end());
  }
  ASSERT_EQ(out.size(), 4u);
  const msgs::BodyFeatures& m = out[0].features;
  EXPECT_EQ(m.status(), want) << msgs::BodyFeatures::Status_Name(m.status()) << ": " << m.reason();
  EXPECT_NE(m.reason().find(reasonHas), std::string::npos) << m.reason();
  EXPECT_EQ(m.features_size(), 0);
  EXPECT_TRUE(m.labels_png().empty());
  EXPECT_EQ(m.header().seq(), front.header().seq());
  for (size_t i = 1; i < 4; ++i) {
    EXPECT_TRUE(detected(out[i].features)) << out[i].features.reason();
  }
  const auto next = feedSet(logic, front.header().seq() + 1);
  ASSERT_EQ(next.size(), 4u);
  for (const auto& x : next) EXPECT_TRUE(detected(x.features)) << x.features.reason();
}

TEST(FeatureDetectorNode, AnUndecodableMaskIsBadInput) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.set_mask_png("not a png");
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "mask_png");
}

TEST(FeatureDetectorNode, AMaskOfTheWrongSizeIsBadInput) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.set_width(320);
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "mask_png");
}

TEST(FeatureDetectorNode, AChainThatDoesNotFitTheMaskIsBadInput) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.set_chain_start_x(s.chain_start_x() + 100);  // the same shape, 100 px to the right
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "chain");
}

TEST(FeatureDetectorNode, AChainLeavingTheImageIsBadInput) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.set_chain_start_x(630);
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "outside");
}

TEST(FeatureDetectorNode, AnOpenChainIsBadInput) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  std::string code = s.chain_code();
  code.pop_back();
  s.set_chain_code(code);
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "chain");
}

TEST(FeatureDetectorNode, NoPersonIsNoPerson) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.set_status(msgs::Silhouette::STATUS_NO_PERSON);
  s.set_flags(msgs::Silhouette::FLAG_EMPTY);
  s.set_reason("no person: nothing in front of the key");
  s.clear_mask_png();
  s.clear_chain_code();
  expectBadFront(s, msgs::BodyFeatures::STATUS_NO_PERSON, "no person");
}

TEST(FeatureDetectorNode, ASegmenterFailureIsBadInputWithItsReason) {
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.set_status(msgs::Silhouette::STATUS_BAD_INPUT);
  s.set_reason("bad input: image: unknown encoding 'yuv422'");
  s.clear_mask_png();
  s.clear_chain_code();
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "yuv422");
  s.set_status(msgs::Silhouette::STATUS_BAD_KEY);
  s.set_reason("no key colour");
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "no key colour");
}

TEST(FeatureDetectorNode, KeyColouredClothesArePassedOn) {
  FeatureDetectorLogic logic = makeLogic();
  msgs::Silhouette front = silhouetteOf(0, 1);
  front.set_flags(front.flags() | msgs::Silhouette::FLAG_JOINED_PIECES);
  feedImages(logic, 1);
  std::vector<Out> out = logic.onSilhouette("front", front);
  for (size_t i = 1; i < 4; ++i) {
    auto more = logic.onSilhouette(studioSet().views[i], silhouetteOf(i, 1));
    out.insert(out.end(), more.begin(), more.end());
  }
  ASSERT_EQ(out.size(), 4u);
  for (const Out& o : out) {
    const bool isFront = o.features.header().frame_id() == front.header().frame_id();
    EXPECT_EQ((o.features.flags() & msgs::BodyFeatures::FLAG_KEY_COLOURED_CLOTHES) != 0, isFront)
        << o.features.header().frame_id() << ": " << o.features.reason();
    if (isFront) {
      EXPECT_EQ(o.features.status(), msgs::BodyFeatures::STATUS_OK) << o.features.reason();
      EXPECT_NE(o.features.reason().find("key's colour"), std::string::npos);
    }
  }
}

TEST(FeatureDetectorNode, AnEmptySilhouetteMessageIsBadInput) {
  msgs::Silhouette s;
  s.mutable_header()->set_seq(1);
  s.mutable_header()->set_stamp_ns(40'000'000);
  expectBadFront(s, msgs::BodyFeatures::STATUS_BAD_INPUT, "bad input");
}

TEST(FeatureDetectorNode, WithoutCalibrationsTheRolesComeFromTheViewNames) {
  FeatureDetectorLogic logic = makeLogic({}, /*calibrate=*/false);
  const auto out = feedSet(logic, 1);
  ASSERT_EQ(out.size(), 4u);
  const char* roles[] = {"front", "left", "back", "right"};
  for (size_t i = 0; i < 4; ++i) {
    const auto& m = out[i].features;
    EXPECT_EQ(m.view_role(), roles[i]);
    EXPECT_TRUE(detected(m)) << m.reason();
    EXPECT_NE(m.reason().find("No calibration"), std::string::npos) << m.reason();
  }
}

TEST(FeatureDetectorNode, AViewWithoutCalibrationOrRoleIsBadInputUntilOneComes) {
  FeatureDetectorNodeOptions o = silhouettesOnly();
  o.views = {"cam0"};
  FeatureDetectorLogic logic = makeLogic(o, false);
  msgs::Silhouette s = silhouetteOf(0, 1);
  s.mutable_header()->set_frame_id("cam0");
  auto out = logic.onSilhouette("cam0", s);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].features.status(), msgs::BodyFeatures::STATUS_BAD_INPUT);
  EXPECT_NE(out[0].features.reason().find("roles=cam0:"), std::string::npos)
      << out[0].features.reason();
  // A bad calibration is named.
  msgs::CameraCalibration bad = studioSet().calibrations[0];
  bad.clear_k();
  logic.onCalibration("cam0", bad);
  s.mutable_header()->set_seq(2);
  out = logic.onSilhouette("cam0", s);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].features.status(), msgs::BodyFeatures::STATUS_BAD_INPUT);
  EXPECT_NE(out[0].features.reason().find("unusable"), std::string::npos)
      << out[0].features.reason();
  // Then the calibration arrives: the view is a front view.
  logic.onCalibration("cam0", studioSet().calibrations[0]);
  std::string source;
  EXPECT_EQ(logic.roleOf("cam0", &source), ViewRole::kFront);
  EXPECT_EQ(source, "calibration");
  s.mutable_header()->set_seq(3);
  out = logic.onSilhouette("cam0", s);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(detected(out[0].features)) << out[0].features.reason();
  EXPECT_EQ(out[0].features.view_role(), "front");
}

TEST(FeatureDetectorNode, RolesSetByHandWin) {
  FeatureDetectorNodeOptions o = silhouettesOnly();
  o.views = {"cam0", "cam2"};
  o.roles = {{"cam0", ViewRole::kFront}, {"cam2", ViewRole::kBack}};
  FeatureDetectorLogic logic = makeLogic(o, false);
  msgs::Silhouette a = silhouetteOf(0, 1), b = silhouetteOf(2, 1);
  EXPECT_TRUE(logic.onSilhouette("cam0", a).empty());
  auto out = logic.onSilhouette("cam2", b);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].features.view_role(), "front");
  EXPECT_EQ(out[1].features.view_role(), "back");
  EXPECT_NE(featureNamed(out[1].features, "l_heel"), nullptr);
  for (const auto& x : out) EXPECT_TRUE(detected(x.features)) << x.features.reason();
}

TEST(FeatureDetectorNode, ACalibrationOfAnotherImageSizeIsIgnoredWithANote) {
  FeatureDetectorLogic logic = makeLogic();
  msgs::CameraCalibration c = studioSet().calibrations[1];
  c.set_width(1280);
  c.set_height(960);
  logic.onCalibration("left", c);
  const auto out = feedSet(logic, 1);
  ASSERT_EQ(out.size(), 4u);
  EXPECT_TRUE(detected(out[1].features));
  EXPECT_NE(out[1].features.reason().find("1280x960"), std::string::npos)
      << out[1].features.reason();
}

// The pixels labelled as `part` in a BodyFeatures message.
int partPixels(const msgs::BodyFeatures& m, BodyPart part) {
  auto labels = decodeBodyFeaturesLabels(m);
  EXPECT_TRUE(labels.isOk()) << labels.status().message();
  return labels.isOk() ? cv::countNonZero(*labels == static_cast<uint8_t>(part)) : 0;
}

// With use_images (the default) a set waits for its images as well, in any order, and the side
// views use them: their near arm differs from the one placed from the front view alone.
TEST(FeatureDetectorNode, ASetWaitsForItsImagesAndTheSideViewsUseThem) {
  FeatureDetectorLogic logic = makeLogic();
  const auto& s = studioSet();
  for (size_t i = 0; i < s.views.size(); ++i) {
    EXPECT_TRUE(logic.onSilhouette(s.views[i], silhouetteOf(i, 4)).empty());
  }
  for (size_t i = 0; i + 1 < s.views.size(); ++i) {
    EXPECT_TRUE(logic.onImage(s.views[i], imageOf(i, 4)).empty());
  }
  EXPECT_EQ(logic.pendingSets(), 1u);
  const auto out = logic.onImage(s.views.back(), imageOf(s.views.size() - 1, 4));
  ASSERT_EQ(out.size(), s.views.size());
  EXPECT_EQ(logic.pendingSets(), 0u);
  // The same set again: its images are late and dropped, nothing waits.
  EXPECT_TRUE(logic.onImage(s.views[0], imageOf(0, 4)).empty());
  EXPECT_EQ(logic.pendingSets(), 0u);

  FeatureDetectorLogic blind = makeLogic(silhouettesOnly());
  std::vector<Out> alone;
  for (size_t i = 0; i < s.views.size(); ++i) {
    for (auto& o : blind.onSilhouette(s.views[i], silhouetteOf(i, 4))) alone.push_back(o);
  }
  ASSERT_EQ(alone.size(), out.size());
  for (size_t k = 0; k < out.size(); ++k) {
    const std::string& view = out[k].features.header().frame_id();
    SCOPED_TRACE(view);
    EXPECT_TRUE(detected(out[k].features)) << out[k].features.reason();
    EXPECT_EQ(out[k].features.reason(), alone[k].features.reason());
    const bool side = view == "left" || view == "right";
    const BodyPart arm = view == "left" ? BodyPart::kLeftArm : BodyPart::kRightArm;
    if (side) {
      EXPECT_NE(partPixels(out[k].features, arm), partPixels(alone[k].features, arm));
    } else {
      EXPECT_EQ(out[k].features.labels_png(), alone[k].features.labels_png());
    }
  }
}

// Counts the outputs whose reason holds `text`.
int reasonsWith(const std::vector<Out>& out, const std::string& text) {
  int n = 0;
  for (const Out& o : out) n += o.features.reason().find(text) != std::string::npos;
  return n;
}

// The camera's images usually come well before their silhouettes (the segmenter is slower):
// they wait in a buffer and start no set, so a segmenter pending_sets sets behind loses nothing.
TEST(FeatureDetectorNode, ImagesFarAheadOfTheirSilhouettesAreKept) {
  FeatureDetectorLogic logic = makeLogic();
  const auto& s = studioSet();
  const int sets = logic.options().pendingSets + 2;
  for (int seq = 1; seq <= sets; ++seq) feedImages(logic, static_cast<uint64_t>(seq));
  EXPECT_EQ(logic.pendingSets(), 0u);
  std::vector<Out> out;
  for (int seq = 1; seq <= sets; ++seq) {
    for (size_t i = 0; i < s.views.size(); ++i) {
      for (auto& o : logic.onSilhouette(s.views[i], silhouetteOf(i, static_cast<uint64_t>(seq)))) {
        out.push_back(std::move(o));
      }
    }
  }
  ASSERT_EQ(out.size(), s.views.size() * static_cast<size_t>(sets));
  for (size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k].features.header().seq(), k / s.views.size() + 1);
    EXPECT_TRUE(detected(out[k].features)) << out[k].features.reason();
  }
  EXPECT_EQ(reasonsWith(out, "image"), 0);
  EXPECT_EQ(reasonsWith(out, "without the other views"), 0);
}

// A lost image holds its set back only until a newer image of that view shows it is not
// coming; the set is then detected, its side view placed from the front view, with a reason.
TEST(FeatureDetectorNode, ALostImageHoldsItsSetOnlyUntilANewerOneComes) {
  FeatureDetectorLogic logic = makeLogic();
  const auto& s = studioSet();
  std::vector<Out> out;
  for (uint64_t seq = 1; seq <= 3; ++seq) {
    for (size_t i = 0; i < s.views.size(); ++i) {
      if (!(seq == 1 && s.views[i] == "left")) {
        for (auto& o : logic.onImage(s.views[i], imageOf(i, seq))) out.push_back(std::move(o));
      }
    }
    for (size_t i = 0; i < s.views.size(); ++i) {
      for (auto& o : logic.onSilhouette(s.views[i], silhouetteOf(i, seq))) out.push_back(o);
    }
    if (seq == 1) {
      EXPECT_TRUE(out.empty());  // still waiting for the left image
    }
  }
  EXPECT_EQ(logic.pendingSets(), 0u);
  ASSERT_EQ(out.size(), 12u);
  for (size_t k = 0; k < out.size(); ++k) {
    const auto& f = out[k].features;
    EXPECT_EQ(f.header().seq(), k / 4 + 1);
    EXPECT_TRUE(detected(f)) << f.reason();
    const bool lost = f.header().seq() == 1 && f.header().frame_id() == "left";
    EXPECT_EQ(f.reason().find("No image of left came for this set") != std::string::npos, lost)
        << f.reason();
  }
}

// A set missing a silhouette is detected when pending_sets newer sets have started, even when
// those newer sets were complete and left at once (they do not fill the queue).
TEST(FeatureDetectorNode, ALostSilhouetteHoldsItsSetForPendingSetsNewerOnes) {
  FeatureDetectorLogic logic = makeLogic();
  const auto& s = studioSet();
  const uint64_t wait = static_cast<uint64_t>(logic.options().pendingSets);
  std::vector<Out> out;
  for (uint64_t seq = 1; seq <= wait + 1; ++seq) {
    feedImages(logic, seq);
    for (size_t i = 0; i < s.views.size(); ++i) {
      if (seq == 1 && i == 0) continue;  // the front silhouette of set 1 is lost
      for (auto& o : logic.onSilhouette(s.views[i], silhouetteOf(i, seq))) out.push_back(o);
    }
  }
  EXPECT_EQ(logic.pendingSets(), 0u);
  ASSERT_EQ(out.size(), 4 * wait + 3);
  EXPECT_EQ(reasonsWith(out, "incomplete (no silhouette from front)"), 3);
  // Sets 2 .. pending_sets came out complete; set 1 when set pending_sets + 1 started, just
  // before that set's own features. (So sets leave out of seq order when one is incomplete.)
  for (size_t k = 0; k < out.size(); ++k) {
    const uint64_t seq = out[k].features.header().seq();
    const size_t first1 = 4 * (wait - 1);
    EXPECT_EQ(seq == 1, k >= first1 && k < first1 + 3) << "output " << k << " is of set " << seq;
  }
}

// Front and back images are never used: the node subscribes to images only of views that
// may be side views (by roles, by name, or of no known role before the calibration).
TEST(FeatureDetectorNode, OnlyViewsThatMayBeSideViewsHaveTheirImagesSubscribed) {
  auto named = FeatureDetectorLogic::create(FeatureDetectorNodeOptions{});
  ASSERT_TRUE(named.isOk());
  EXPECT_FALSE(named->subscribesImage("front"));
  EXPECT_TRUE(named->subscribesImage("left"));
  EXPECT_FALSE(named->subscribesImage("back"));
  EXPECT_TRUE(named->subscribesImage("right"));
  EXPECT_FALSE(named->subscribesImage("top"));  // not a view of this node
  FeatureDetectorNodeOptions o;
  o.views = {"cam0", "cam1", "cam2"};
  o.roles = {{"cam0", ViewRole::kFront}, {"cam1", ViewRole::kLeft}};
  auto byRole = FeatureDetectorLogic::create(o);
  ASSERT_TRUE(byRole.isOk());
  EXPECT_FALSE(byRole->subscribesImage("cam0"));
  EXPECT_TRUE(byRole->subscribesImage("cam1"));
  EXPECT_TRUE(byRole->subscribesImage("cam2"));  // its calibration may make it a side view
  o.useImages = false;
  auto none = FeatureDetectorLogic::create(o);
  ASSERT_TRUE(none.isOk());
  for (const auto& v : o.views) EXPECT_FALSE(none->subscribesImage(v)) << v;
}

// Views without a role by name wait for their calibration; their images are kept meanwhile,
// so a set whose images came before the calibrations still has them.
TEST(FeatureDetectorNode, ImagesBeforeTheCalibrationsAreKept) {
  FeatureDetectorNodeOptions o;
  o.views = {"cam0", "cam1", "cam2", "cam3"};
  FeatureDetectorLogic logic = makeLogic(o, /*calibrate=*/false);
  const auto& s = studioSet();
  for (size_t i = 0; i < 4; ++i) EXPECT_TRUE(logic.onImage(o.views[i], imageOf(i, 1)).empty());
  for (size_t i = 0; i < 4; ++i)
    EXPECT_TRUE(logic.onCalibration(o.views[i], s.calibrations[i]).empty());
  std::vector<Out> out;
  for (size_t i = 0; i < 4; ++i) {
    for (auto& x : logic.onSilhouette(o.views[i], silhouetteOf(i, 1))) out.push_back(x);
  }
  ASSERT_EQ(out.size(), 4u);
  for (const Out& x : out) {
    EXPECT_TRUE(detected(x.features)) << x.features.reason();
    EXPECT_EQ(x.features.reason().find("image"), std::string::npos) << x.features.reason();
  }
}

// Silhouettes more than the buffer behind the images lose the side views' outlines, and the
// reason says why and what to do (not that no image came).
TEST(FeatureDetectorNode, ImagesDroppedFromTheBufferAreNamedAsSuch) {
  FeatureDetectorNodeOptions o;
  o.pendingSets = 1;  // a buffer of 4 images per view
  FeatureDetectorLogic logic = makeLogic(o);
  const auto& s = studioSet();
  for (uint64_t seq = 1; seq <= 6; ++seq) feedImages(logic, seq);
  std::vector<Out> out;
  for (size_t i = 0; i < s.views.size(); ++i) {
    for (auto& x : logic.onSilhouette(s.views[i], silhouetteOf(i, 1))) out.push_back(x);
  }
  ASSERT_EQ(out.size(), 4u);
  for (const Out& x : out) {
    const std::string& v = x.features.header().frame_id();
    const bool side = v == "left" || v == "right";
    EXPECT_EQ(x.features.reason().find("dropped from the buffer") != std::string::npos, side)
        << x.features.reason();
    EXPECT_EQ(x.features.reason().find("No image"), std::string::npos) << x.features.reason();
  }
}

// A view named "front" whose calibration makes it a side view has no image subscription: the
// reason says so and how to fix it.
TEST(FeatureDetectorNode, ASideViewNamedFrontIsToldToBeRenamed) {
  FeatureDetectorNodeOptions o;
  o.views = {"front", "back"};
  FeatureDetectorLogic logic = makeLogic(o, /*calibrate=*/false);
  const auto& s = studioSet();
  EXPECT_FALSE(logic.subscribesImage("front"));
  logic.onCalibration("front", s.calibrations[1]);  // the left camera's
  logic.onCalibration("back", s.calibrations[2]);
  std::vector<Out> out = logic.onSilhouette("front", silhouetteOf(1, 1));
  for (auto& x : logic.onSilhouette("back", silhouetteOf(2, 1))) out.push_back(x);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_NE(out[0].features.reason().find("roles=front:left"), std::string::npos)
      << out[0].features.reason();
  EXPECT_EQ(out[1].features.reason().find("roles="), std::string::npos);
}

TEST(FeatureDetectorNode, AnImageOfAViewOutsideViewsOrOfAFrontViewWaitsNowhere) {
  FeatureDetectorLogic logic = makeLogic();
  EXPECT_TRUE(logic.onImage("top", imageOf(0, 1)).empty());
  EXPECT_TRUE(logic.onImage("front", imageOf(0, 1)).empty());
  EXPECT_EQ(logic.pendingSets(), 0u);
}

// A set whose images never come (no camera, silhouettes from elsewhere) is detected when
// pending_sets newer ones have started, and the reason says what was missing and what to do.
TEST(FeatureDetectorNode, MissingImagesAreNamedWithTheWayOut) {
  FeatureDetectorNodeOptions o;
  o.pendingSets = 1;
  FeatureDetectorLogic logic = makeLogic(o);
  const auto& s = studioSet();
  for (size_t i = 0; i < s.views.size(); ++i) {
    EXPECT_TRUE(logic.onSilhouette(s.views[i], silhouetteOf(i, 1)).empty());
  }
  EXPECT_TRUE(logic.onImage("front", imageOf(0, 1)).empty());
  const auto out = logic.onSilhouette("front", silhouetteOf(0, 2));
  ASSERT_EQ(out.size(), s.views.size());
  for (const Out& x : out) {
    const std::string& r = x.features.reason();
    EXPECT_TRUE(detected(x.features)) << r;
    // Only the side views use their images; the front one came and was not needed.
    EXPECT_NE(r.find("no image from left, right"), std::string::npos) << r;
    EXPECT_EQ(r.find("no silhouette"), std::string::npos) << r;
    EXPECT_NE(r.find("use_images=false"), std::string::npos) << r;
  }
}

// An image that cannot be decoded costs the side view its outline, not its features.
TEST(FeatureDetectorNode, AnUndecodableImageIsNamedAndTheViewStillDetected) {
  FeatureDetectorLogic logic = makeLogic();
  const auto& s = studioSet();
  std::vector<Out> out;
  for (size_t i = 0; i < s.views.size(); ++i) {
    msgs::Image im = imageOf(i, 3);
    if (s.views[i] == "left") im.set_encoding("bogus");
    for (auto& x : logic.onImage(s.views[i], im)) out.push_back(x);
    for (auto& x : logic.onSilhouette(s.views[i], silhouetteOf(i, 3))) out.push_back(x);
  }
  ASSERT_EQ(out.size(), s.views.size());
  for (const Out& x : out) {
    const std::string& r = x.features.reason();
    EXPECT_TRUE(detected(x.features)) << r;
    const bool left = x.features.header().frame_id() == "left";
    EXPECT_EQ(r.find("The image of left cannot be read") != std::string::npos, left) << r;
  }
}

TEST(FeatureDetectorNode, Parameters) {
  ParamSet p;
  ASSERT_TRUE(p.addOverride("views=front, back").isOk());
  ASSERT_TRUE(p.addOverride("roles=front:front,back:back").isOk());
  ASSERT_TRUE(p.addOverride("pending_sets=7").isOk());
  ASSERT_TRUE(p.addOverride("min_arm_gap=0.08").isOk());
  ASSERT_TRUE(p.addOverride("use_images=false").isOk());
  ASSERT_TRUE(p.addOverride("arm_edge_search=5").isOk());
  auto o = declareFeatureDetectorParams(p);
  ASSERT_TRUE(o.isOk()) << o.status().message();
  ASSERT_TRUE(p.check().isOk());
  EXPECT_EQ(o->views, (std::vector<std::string>{"front", "back"}));
  EXPECT_EQ(o->roles.at("back"), ViewRole::kBack);
  EXPECT_EQ(o->pendingSets, 7);
  EXPECT_DOUBLE_EQ(o->features.minArmGap, 0.08);
  EXPECT_FALSE(o->useImages);
  EXPECT_EQ(o->features.armEdgeSearch, 5);
  EXPECT_TRUE(o->validate().isOk());

  EXPECT_FALSE(parseViewRoles("front").isOk());
  EXPECT_FALSE(parseViewRoles("front:top").isOk());
  EXPECT_FALSE(parseViewRoles("front:front,front:back").isOk());
  EXPECT_TRUE(parseViewRoles("").isOk());

  FeatureDetectorNodeOptions bad;
  bad.pendingSets = 0;
  EXPECT_FALSE(bad.validate().isOk());
  bad = {};
  bad.views = {"front", "front"};
  EXPECT_FALSE(bad.validate().isOk());
  bad = {};
  bad.features.armEdgeSearch = 50;
  EXPECT_NE(bad.validate().message().find("arm_edge_search"), std::string::npos);
  bad = {};
  bad.roles = {{"cam9", ViewRole::kLeft}};
  EXPECT_FALSE(bad.validate().isOk());
  EXPECT_FALSE(FeatureDetectorLogic::create(bad).isOk());
}

}  // namespace
}  // namespace modelcap
