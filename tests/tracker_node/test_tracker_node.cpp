// modelcap-tracker's logic without sockets: frame sets before the avatar held and tracked when
// it arrives, one pose per complete set, FAILED and broken avatars said and not used, views
// without a calibration or a person, bad parameters refused.
#include <gtest/gtest.h>

#include "../support/param_test_util.hpp"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"
#include "modelcap/studio/studio.hpp"
#include "modelcap/tracker/tracker_node.hpp"

namespace modelcap {
namespace {

// The first frames of the arm raise (subject 612, studio realism, 2 frames of lead-in) as the
// tracker receives them: each view's calibration, the segmenter's silhouettes per set and the
// avatar built from the first set.
struct Feed {
  std::vector<std::string> views;
  std::vector<msgs::CameraCalibration> calibrations;
  std::vector<std::vector<msgs::Silhouette>> sets;  // [set][view], header seq = set
  msgs::Avatar avatar;  // built from the first set (the capture pose), as the builder node does
  std::vector<std::vector<Eigen::Vector3d>> joints;  // [set][joint], the truth
};

const Feed& feed() {
  static const Feed f = [] {
    Feed out;
    StudioOptions o;
    o.subjectSeed = 612;
    o.motion = "arm-raise";
    o.leadIn = 2;
    o.realism = "studio";
    o.centre = true;
    auto studio = Studio::create(o);
    MC_CHECK(studio.isOk(), studio.status().message());
    auto seg = SegmenterLogic::create(SegmenterNodeOptions{});
    MC_CHECK(seg.isOk(), seg.status().message());
    for (const auto& c : (*studio)->cameras()) {
      out.views.push_back(c.name);
      out.calibrations.push_back(toCalibrationMsg(c));
    }
    for (int k = 0; k < 6; ++k) {
      StudioFrame frame;
      MC_CHECK((*studio)->frame(k, &frame).isOk(), "frame");
      std::vector<msgs::Silhouette> set;
      for (size_t v = 0; v < out.views.size(); ++v) {
        msgs::Image img;
        MC_CHECK(toImageMsg(frame.views[v].render.colour, "raw", 90, &img).isOk(), "image");
        img.mutable_header()->set_frame_id(out.views[v]);
        img.mutable_header()->set_seq(static_cast<uint64_t>(k));
        img.mutable_header()->set_stamp_ns(frame.stampNs);
        set.push_back(seg->process(out.views[v], img).silhouette);
      }
      if (k == 0) {
        std::vector<cv::Mat> images;
        for (const auto& v : frame.views) images.push_back(v.render.colour);
        AvatarBuilderOptions bo;
        bo.texture.size = 256;
        bo.refine = false;
        AvatarBuilder builder(bo);
        const Avatar a = builder.build(frontEndInputs((*studio)->cameras(), images));
        MC_CHECK(a.built(), a.reason);
        out.avatar = toMessage(a);
      }
      out.sets.push_back(set);
      out.joints.push_back(frame.jointPositions);
    }
    return out;
  }();
  return f;
}

std::unique_ptr<TrackerLogic> makeLogic(const TrackerNodeOptions& o = {}) {
  auto logic = TrackerLogic::create(o);
  MC_CHECK(logic.isOk(), logic.status().message());
  return std::move(*logic);
}

void calibrate(TrackerLogic* logic, size_t skip = 99) {
  std::vector<std::string> w;
  for (size_t v = 0; v < feed().views.size(); ++v)
    if (v != skip) logic->onCalibration(feed().views[v], feed().calibrations[v], &w);
  EXPECT_TRUE(w.empty());
}

// The poses that came out of feeding set `k` (and what was said).
std::vector<TrackerLogic::Output> feedSet(TrackerLogic* logic, int k,
                                          const std::function<void(msgs::Silhouette*)>& edit = {}) {
  std::vector<TrackerLogic::Output> out;
  for (size_t v = 0; v < feed().views.size(); ++v) {
    msgs::Silhouette s = feed().sets[static_cast<size_t>(k)][v];
    if (edit) edit(&s);
    for (auto& o : logic->onSilhouette(feed().views[v], s)) out.push_back(std::move(o));
  }
  return out;
}

std::vector<msgs::BodyPose> poses(const std::vector<TrackerLogic::Output>& out) {
  std::vector<msgs::BodyPose> p;
  for (const auto& o : out)
    if (o.pose) p.push_back(*o.pose);
  return p;
}

double errorMm(const msgs::BodyPose& p, int set) {
  const auto& truth = feed().joints[static_cast<size_t>(set)];
  EXPECT_EQ(static_cast<size_t>(p.joints_size()), truth.size());
  double sum = 0;
  for (int j = 0; j < p.joints_size() && j < static_cast<int>(truth.size()); ++j) {
    const auto& q = p.joints(j);
    sum += (Eigen::Vector3d(q.x(), q.y(), q.z()) - truth[static_cast<size_t>(j)]).norm();
  }
  return 1000 * sum / static_cast<double>(truth.size());
}

TEST(TrackerLogic, SetsBeforeTheAvatarAreHeldAndTrackedWhenItArrives) {
  auto logic = makeLogic();
  calibrate(logic.get());
  std::vector<std::string> said;
  for (int k = 0; k < 3; ++k) {
    auto out = feedSet(logic.get(), k);
    EXPECT_TRUE(poses(out).empty());
    for (const auto& o : out) said.insert(said.end(), o.warnings.begin(), o.warnings.end());
  }
  ASSERT_EQ(said.size(), 1u);  // said once
  EXPECT_NE(said[0].find("no avatar yet"), std::string::npos) << said[0];
  // The avatar arrives: the held sets are tracked in order, from its capture pose.
  auto held = poses(logic->onAvatar(feed().avatar));
  ASSERT_EQ(held.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(held[k].header().seq(), static_cast<uint64_t>(k));
    EXPECT_EQ(held[k].header().stamp_ns(), feed().sets[k][0].header().stamp_ns());
    EXPECT_EQ(held[k].status(), msgs::BodyPose::STATUS_TRACKING) << held[k].reason();
    EXPECT_EQ(held[k].correspondences_size(), 4);
    EXPECT_LT(errorMm(held[k], k), 15.0);
  }
  // Later sets: one pose each.
  for (int k = 3; k < 6; ++k) {
    auto p = poses(feedSet(logic.get(), k));
    ASSERT_EQ(p.size(), 1u);
    EXPECT_EQ(p[0].header().seq(), static_cast<uint64_t>(k));
    EXPECT_LT(errorMm(p[0], k), 15.0);
  }
  EXPECT_EQ(logic->tracked(), 6u);
}

TEST(TrackerLogic, OnlyTheLastPendingSetsAreHeld) {
  TrackerNodeOptions o;
  o.pendingSets = 2;
  auto logic = makeLogic(o);
  calibrate(logic.get());
  for (int k = 0; k < 4; ++k) feedSet(logic.get(), k);
  auto held = poses(logic->onAvatar(feed().avatar));
  ASSERT_EQ(held.size(), 2u);
  EXPECT_EQ(held[0].header().seq(), 2u);
  EXPECT_EQ(held[1].header().seq(), 3u);
}

TEST(TrackerLogic, FailedAndBrokenAvatarsAreSaidAndNotUsed) {
  auto logic = makeLogic();
  calibrate(logic.get());
  msgs::Avatar failed;
  failed.set_status(msgs::Avatar::STATUS_FAILED);
  failed.set_reason("no person in view 'front'");
  auto out = logic->onAvatar(failed);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].pose);
  ASSERT_EQ(out[0].warnings.size(), 1u);
  EXPECT_NE(out[0].warnings[0].find("no person in view 'front'"), std::string::npos);
  msgs::Avatar broken = feed().avatar;
  broken.mutable_triangles()->RemoveLast();  // not whole triangles
  out = logic->onAvatar(broken);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NE(out[0].warnings[0].find("broken"), std::string::npos) << out[0].warnings[0];
  EXPECT_TRUE(poses(feedSet(logic.get(), 0)).empty());
  // A good one: tracking starts (the set held meanwhile first).
  EXPECT_EQ(poses(logic->onAvatar(feed().avatar)).size(), 1u);
  EXPECT_EQ(poses(feedSet(logic.get(), 1)).size(), 1u);
}

TEST(TrackerLogic, AViewWithoutCalibrationIsLeftOutAndSaid) {
  auto logic = makeLogic();
  calibrate(logic.get(), /*skip=*/1);
  logic->onAvatar(feed().avatar);
  auto p = poses(feedSet(logic.get(), 0));
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NE(p[0].reason().find("left out: no calibration of view 'left'"), std::string::npos)
      << p[0].reason();
  EXPECT_EQ(p[0].correspondences_size(), 3);
  EXPECT_NE(p[0].status(), msgs::BodyPose::STATUS_LOST);
  // A calibration that is not one is refused with its reason.
  std::vector<std::string> w;
  msgs::CameraCalibration bad = feed().calibrations[1];
  bad.set_width(0);
  logic->onCalibration("left", bad, &w);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("calibration of left refused"), std::string::npos) << w[0];
}

TEST(TrackerLogic, NobodyInViewIsLostAndTheReturnIsFollowed) {
  auto logic = makeLogic();
  calibrate(logic.get());
  logic->onAvatar(feed().avatar);
  for (int k = 0; k < 3; ++k) ASSERT_EQ(poses(feedSet(logic.get(), k)).size(), 1u);
  for (int k = 3; k < 5; ++k) {
    auto p = poses(feedSet(logic.get(), k, [](msgs::Silhouette* s) {
      s->set_status(msgs::Silhouette::STATUS_NO_PERSON);
    }));
    ASSERT_EQ(p.size(), 1u);
    EXPECT_EQ(p[0].status(), msgs::BodyPose::STATUS_LOST);
    EXPECT_NE(p[0].reason().find("is the person in view?"), std::string::npos) << p[0].reason();
  }
  auto p = poses(feedSet(logic.get(), 5));
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].status(), msgs::BodyPose::STATUS_TRACKING) << p[0].reason();
  EXPECT_LT(errorMm(p[0], 5), 15.0);
}

TEST(TrackerLogic, ASilhouetteThatDoesNotDecodeIsLeftOut) {
  auto logic = makeLogic();
  calibrate(logic.get());
  logic->onAvatar(feed().avatar);
  auto p = poses(feedSet(logic.get(), 0, [](msgs::Silhouette* s) {
    if (s->header().frame_id() == "back") s->set_mask_png("not a png");
  }));
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NE(p[0].reason().find("the silhouette of 'back' does not decode"), std::string::npos)
      << p[0].reason();
  EXPECT_EQ(p[0].correspondences_size(), 3);
}

TEST(TrackerParams, BadValuesAreRefused) {
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"pending_sets=0"}, "pending_sets"));
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"views=front,front"}, "given twice"));
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"views=,"}, "no views"));
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"views=[]"}, "no views"));
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"dofs=42"}, "give paper21 or full"));
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"max_iterations=0"}, "maxIterations"));
  EXPECT_TRUE(testing::paramsRefused(declareTrackerParams, {"search_px=-1"}, "searchPx"));
  ParamSet ok;
  ASSERT_TRUE(ok.addOverride("dofs=full").isOk());
  auto r = declareTrackerParams(ok);
  ASSERT_TRUE(r.isOk());
  EXPECT_TRUE(r->validate().isOk());
  EXPECT_EQ(r->tracker.dofs, DofSet::kFull);
  EXPECT_EQ(r->views.size(), 4u);
}

}  // namespace
}  // namespace modelcap
