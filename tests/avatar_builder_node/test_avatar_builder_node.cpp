// modelcap-avatar-builder's logic without sockets: frame sets gathered across views and
// kinds, one build per capture, rebuilds on request, failures published once with a reason,
// incomplete sets dropped with a warning naming what they missed, bad parameters refused.
#include <gtest/gtest.h>

#include <limits>

#include "../feature_detector_node/feature_test_util.hpp"
#include "../support/param_test_util.hpp"
#include "modelcap/avatar/avatar.hpp"
#include "modelcap/avatar_builder/avatar_builder_node.hpp"
#include "modelcap/feature_detector/feature_detector_node.hpp"

namespace modelcap {
namespace {

using fdtest::studioSet;

// The feature-detector's output for the studio set, with the set's header.
const std::vector<msgs::BodyFeatures>& features() {
  static const std::vector<msgs::BodyFeatures> out = [] {
    const auto& s = studioSet();
    auto fd = FeatureDetectorLogic::create(FeatureDetectorNodeOptions{});
    MC_CHECK(fd.isOk(), fd.status().message());
    for (size_t i = 0; i < s.views.size(); ++i)
      (void)fd->onCalibration(s.views[i], s.calibrations[i]);
    std::vector<FeatureDetectorLogic::Output> all;
    for (size_t i = 0; i < s.views.size(); ++i) {
      for (auto& o : fd->onImage(s.views[i], s.images[i])) all.push_back(o);
      for (auto& o : fd->onSilhouette(s.views[i], s.silhouettes[i])) all.push_back(o);
    }
    std::vector<msgs::BodyFeatures> f(s.views.size());
    for (auto& o : all) f[o.viewIndex] = o.features;
    return f;
  }();
  return out;
}

template <typename T>
T withSeq(T m, uint64_t seq) {
  m.mutable_header()->set_seq(seq);
  m.mutable_header()->set_stamp_ns(static_cast<int64_t>(seq) * 40000000);
  return m;
}

AvatarBuilderNodeOptions fastOptions() {
  AvatarBuilderNodeOptions o;
  o.builder.texture.size = 256;
  o.builder.refine = false;
  return o;
}

// Feeds frame set `seq` (every view: silhouette, features, image); returns what came out.
std::vector<AvatarBuilderLogic::Output> feedSet(AvatarBuilderLogic* logic, uint64_t seq,
                                                bool images = true, size_t skipImageOf = 99) {
  const auto& s = studioSet();
  std::vector<AvatarBuilderLogic::Output> out;
  auto keep = [&](AvatarBuilderLogic::Output o) {
    if (o.avatar || !o.warnings.empty()) out.push_back(std::move(o));
  };
  for (size_t i = 0; i < s.views.size(); ++i) {
    keep(logic->onSilhouette(s.views[i], withSeq(s.silhouettes[i], seq)));
    keep(logic->onFeatures(s.views[i], withSeq(features()[i], seq)));
    if (images && i != skipImageOf) keep(logic->onImage(s.views[i], withSeq(s.images[i], seq)));
  }
  return out;
}

void calibrate(AvatarBuilderLogic* logic) {
  const auto& s = studioSet();
  std::vector<std::string> w;
  for (size_t i = 0; i < s.views.size(); ++i)
    logic->onCalibration(s.views[i], s.calibrations[i], &w);
  EXPECT_TRUE(w.empty());
}

int avatars(const std::vector<AvatarBuilderLogic::Output>& out) {
  int n = 0;
  for (const auto& o : out) n += o.avatar.has_value();
  return n;
}

TEST(AvatarBuilderLogic, ACompleteSetGivesOneAvatarAndLaterSetsNone) {
  auto logic = AvatarBuilderLogic::create(fastOptions());
  ASSERT_TRUE(logic.isOk()) << logic.status().message();
  calibrate(logic->get());
  auto out = feedSet(logic->get(), 0);
  ASSERT_EQ(avatars(out), 1);
  const msgs::Avatar& m = *out.back().avatar;
  EXPECT_EQ(m.status(), msgs::Avatar::STATUS_OK) << m.reason();
  EXPECT_EQ(m.header().seq(), 0u);
  EXPECT_EQ(m.views_size(), 4);
  auto a = fromMessage(m);
  ASSERT_TRUE(a.isOk()) << a.status().message();
  EXPECT_EQ(a->texture.cols, 256);
  for (const auto& f : a->fits) EXPECT_GT(f.iou, 0.95) << f.view;
  // A video goes on: nothing more is built...
  EXPECT_EQ(avatars(feedSet(logic->get(), 1)), 0);
  EXPECT_EQ((*logic)->builds(), 1);
  // ...until a rebuild is asked for: the next complete set.
  (*logic)->requestRebuild();
  out = feedSet(logic->get(), 2);
  ASSERT_EQ(avatars(out), 1);
  EXPECT_EQ(out.back().avatar->header().seq(), 2u);
}

TEST(AvatarBuilderLogic, SameMessagesGiveTheSameBytes) {
  std::string first;
  for (int run = 0; run < 2; ++run) {
    auto logic = AvatarBuilderLogic::create(fastOptions());
    ASSERT_TRUE(logic.isOk());
    calibrate(logic->get());
    auto out = feedSet(logic->get(), 0);
    ASSERT_EQ(avatars(out), 1);
    std::string bytes;
    ASSERT_TRUE(out.back().avatar->SerializeToString(&bytes));
    if (run == 0) first = bytes;
    EXPECT_EQ(bytes, first);
  }
}

TEST(AvatarBuilderLogic, WithoutCalibrationsAFailureIsPublishedOnceWithItsReason) {
  auto logic = AvatarBuilderLogic::create(fastOptions());
  ASSERT_TRUE(logic.isOk());
  auto out = feedSet(logic->get(), 0);
  ASSERT_EQ(avatars(out), 1);
  const msgs::Avatar& m = *out.back().avatar;
  EXPECT_EQ(m.status(), msgs::Avatar::STATUS_FAILED);
  EXPECT_NE(m.reason().find("no calibration of view 'front'"), std::string::npos) << m.reason();
  EXPECT_EQ(m.positions_size(), 0);
  // The same failure again: said in the log, not published again.
  out = feedSet(logic->get(), 1);
  EXPECT_EQ(avatars(out), 0);
  ASSERT_FALSE(out.empty());
  EXPECT_NE(out.back().warnings.back().find("no avatar"), std::string::npos);
  // The calibrations come: the next set is built.
  calibrate(logic->get());
  out = feedSet(logic->get(), 2);
  ASSERT_EQ(avatars(out), 1);
  EXPECT_EQ(out.back().avatar->status(), msgs::Avatar::STATUS_OK);
}

TEST(AvatarBuilderLogic, ABadCalibrationIsNamed) {
  auto logic = AvatarBuilderLogic::create(fastOptions());
  ASSERT_TRUE(logic.isOk());
  calibrate(logic->get());
  msgs::CameraCalibration bad = studioSet().calibrations[1];
  bad.set_r(0, 5.0);  // not a rotation
  std::vector<std::string> w;
  (*logic)->onCalibration("left", bad, &w);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("left"), std::string::npos);
  auto out = feedSet(logic->get(), 0);
  ASSERT_EQ(avatars(out), 1);
  const msgs::Avatar& m = *out.back().avatar;
  EXPECT_EQ(m.status(), msgs::Avatar::STATUS_PARTIAL) << m.reason();
  EXPECT_NE(m.reason().find("calibration of view 'left' was refused"), std::string::npos)
      << m.reason();
}

TEST(AvatarBuilderLogic, AnIncompleteSetIsDroppedNamingWhatItMissed) {
  AvatarBuilderNodeOptions o = fastOptions();
  o.pendingSets = 1;
  auto logic = AvatarBuilderLogic::create(o);
  ASSERT_TRUE(logic.isOk());
  calibrate(logic->get());
  auto out = feedSet(logic->get(), 0, true, /*skipImageOf=*/1);
  EXPECT_EQ(avatars(out), 0);
  out = feedSet(logic->get(), 1);
  std::string warnings;
  for (const auto& x : out) {
    for (const auto& w : x.warnings) warnings += w + "\n";
  }
  EXPECT_NE(warnings.find("#0 dropped incomplete (no image of left)"), std::string::npos)
      << warnings;
  ASSERT_EQ(avatars(out), 1);
  EXPECT_EQ(out.back().avatar->header().seq(), 1u);
}

TEST(AvatarBuilderLogic, WithoutImagesTheAvatarIsGrey) {
  AvatarBuilderNodeOptions o = fastOptions();
  o.useImages = false;
  auto logic = AvatarBuilderLogic::create(o);
  ASSERT_TRUE(logic.isOk());
  calibrate(logic->get());
  auto out = feedSet(logic->get(), 0, /*images=*/false);
  ASSERT_EQ(avatars(out), 1);
  EXPECT_EQ(out.back().avatar->status(), msgs::Avatar::STATUS_OK);
  EXPECT_NE(out.back().avatar->reason().find("untextured"), std::string::npos)
      << out.back().avatar->reason();
}

TEST(AvatarBuilderLogic, FeaturesThatDoNotDecodeLeaveTheirViewOut) {
  auto logic = AvatarBuilderLogic::create(fastOptions());
  ASSERT_TRUE(logic.isOk());
  calibrate(logic->get());
  const auto& s = studioSet();
  std::vector<AvatarBuilderLogic::Output> out;
  for (size_t i = 0; i < s.views.size(); ++i) {
    msgs::BodyFeatures f = features()[i];
    if (i == 3) f.set_view_role("sideways");
    if (i == 1) f.set_sole_y(std::numeric_limits<double>::quiet_NaN());
    out.push_back((*logic)->onSilhouette(s.views[i], s.silhouettes[i]));
    out.push_back((*logic)->onFeatures(s.views[i], f));
    out.push_back((*logic)->onImage(s.views[i], s.images[i]));
  }
  ASSERT_EQ(avatars(out), 1);
  const msgs::Avatar& m = *out.back().avatar;
  // Both side views left out (one with an unknown role, one with a NaN limit): no depth.
  EXPECT_EQ(m.status(), msgs::Avatar::STATUS_FAILED);
  EXPECT_NE(m.reason().find("the features of 'right' do not decode"), std::string::npos)
      << m.reason();
}

TEST(AvatarBuilderParams, BadValuesAreRefused) {
  EXPECT_TRUE(
      testing::paramsRefused(declareAvatarBuilderParams, {"pending_sets=0"}, "pending_sets"));
  EXPECT_TRUE(
      testing::paramsRefused(declareAvatarBuilderParams, {"views=front,front"}, "given twice"));
  EXPECT_TRUE(
      testing::paramsRefused(declareAvatarBuilderParams, {"texture_size=1000"}, "power of two"));
  EXPECT_TRUE(testing::paramsRefused(declareAvatarBuilderParams, {"png_compression=12"},
                                     "png_compression"));
  EXPECT_TRUE(testing::paramsRefused(declareAvatarBuilderParams, {"refine=maybe"}, "refine"));
  ParamSet ok;
  auto r = declareAvatarBuilderParams(ok);
  ASSERT_TRUE(r.isOk());
  EXPECT_TRUE(r->validate().isOk());
  EXPECT_EQ(r->views.size(), 4u);
}

}  // namespace
}  // namespace modelcap
