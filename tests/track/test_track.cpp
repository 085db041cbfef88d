// The tracker (paper section 3) against the studio's truth: a capture folder of a held-out
// subject tracked from its capture pose, scored by the same evaluation as
// 'modelcap eval tracking'; LOST and recovery; determinism; the paper's one view; 41 DOF;
// bad inputs and options refused with what is wrong.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/evaluation/tracking_eval.hpp"
#include "modelcap/studio/studio.hpp"
#include "modelcap/studio/studio_capture.hpp"
#include "modelcap/studio/studio_subject.hpp"
#include "modelcap/track/track_capture.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;

// Subject 612 is one of the held-out bodies (docs/tracking.md): never tuned on.
constexpr uint64_t kHeldOut = 612;

StudioOptions armRaise(int frames, int leadIn) {
  StudioOptions o;
  o.subjectSeed = kHeldOut;
  o.motion = "arm-raise";
  o.frames = frames;
  o.leadIn = leadIn;
  o.realism = "studio";
  o.centre = true;
  return o;
}

// Capture folders, written once per test binary: the arm raise, the raise in 30 frames (3x the
// bag's pace) after 10 of lead-in from the capture pose; two still frames, for the tests that
// need a folder but not a motion.
fs::path scratch() {
  return fs::temp_directory_path() / ("modelcap-test-track-" + std::to_string(getpid()));
}

std::string writeCapture(const std::string& name, const StudioOptions& o) {
  const fs::path p = scratch() / name;
  fs::remove_all(p);
  auto studio = Studio::create(o);
  MC_CHECK(studio.isOk(), studio.status().message());
  MC_CHECK(writeStudioCapture(**studio, p.string()).isOk(), "capture");
  return p.string();
}

const std::string& armRaiseCapture() {
  static const std::string dir = writeCapture("arm-raise", armRaise(30, 10));
  return dir;
}

const std::string& stillCapture() {
  static const std::string dir = [] {
    StudioOptions o = armRaise(2, 0);
    o.motion = "still";
    return writeCapture("still", o);
  }();
  return dir;
}

struct CaptureRemover {
  ~CaptureRemover() {
    std::error_code ec;
    fs::remove_all(scratch(), ec);
  }
} removeAtExit;

std::vector<msgs::BodyPose> messages(const TrackedCapture& t, const KinematicModel& model) {
  std::vector<std::string> names;
  for (const auto& c : t.cameras) names.push_back(c.name);
  std::vector<msgs::BodyPose> out;
  for (size_t i = 0; i < t.results.size(); ++i) {
    msgs::Header h;
    h.set_seq(static_cast<uint64_t>(t.frames[i]));
    h.set_stamp_ns(t.stampsNs[i]);
    h.set_frame_id("world");
    out.push_back(trackResultToMessage(model, t.results[i], h, names));
  }
  return out;
}

struct Scored {
  TrackedCapture tracked;
  TrackingEvaluation eval;
};

Scored trackAndScore(const TrackCaptureOptions& o, const Avatar& avatar) {
  Scored r;
  auto t = trackCapture(armRaiseCapture(), avatar, o);
  MC_CHECK(t.isOk(), t.status().message());
  r.tracked = std::move(*t);
  const KinematicModel model(avatar.skeleton, o.tracker.dofs);
  auto e = evaluateTracking(armRaiseCapture(), messages(r.tracked, model), &avatar);
  MC_CHECK(e.isOk(), e.status().message());
  r.eval = std::move(*e);
  return r;
}

const Avatar& truthAvatar() {
  static const Avatar a = [] {
    auto subject = makeStudioSubject(kHeldOut);
    MC_CHECK(subject.isOk(), subject.status().message());
    return subjectAvatar(*subject);
  }();
  return a;
}

TEST(Tracker, FourViewsFollowTheArmRaiseOfAHeldOutSubject) {
  const Scored r = trackAndScore(TrackCaptureOptions{}, truthAvatar());
  const TrackingEvaluation& e = r.eval;
  ASSERT_EQ(e.frames, 40);
  EXPECT_EQ(e.lost, 0);
  // Measured 1.2 mm mean over 100 frames; the target is 25 mm mean, 60 mm worst.
  EXPECT_LT(e.mpjpeMm, 8.0) << formatTrackingEvaluation(e);
  EXPECT_LT(e.worstFrameMm, 20.0) << formatTrackingEvaluation(e);
  ASSERT_EQ(e.reprojection.size(), 4u);
  for (const auto& v : e.reprojection) EXPECT_GT(v.meanIou, 0.95) << v.view;
  for (const auto& res : r.tracked.results) {
    EXPECT_EQ(res.correspondences.size(), 4u);
    EXPECT_GT(res.iterations, 0);
    EXPECT_LT(res.residualPx, 3.0);
  }
}

// The first 16 frames of the arm raise at its own pace (4 of lead-in) with their true masks,
// for driving a Tracker directly.
struct Clip {
  std::vector<Camera> cameras;
  std::vector<std::vector<cv::Mat>> masks;           // [frame][view]
  std::vector<std::vector<Eigen::Vector3d>> joints;  // [frame][joint]
};

const Clip& armClip() {
  static const Clip c = [] {
    Clip clip;
    auto studio = Studio::create(armRaise(100, 4));
    MC_CHECK(studio.isOk(), studio.status().message());
    clip.cameras = (*studio)->cameras();
    for (int f = 0; f < 16; ++f) {
      StudioFrame frame;
      MC_CHECK((*studio)->frame(f, &frame).isOk(), "frame");
      std::vector<cv::Mat> m;
      for (const auto& v : frame.views) m.push_back(v.render.mask.clone());
      clip.masks.push_back(m);
      clip.joints.push_back(frame.jointPositions);
    }
    return clip;
  }();
  return c;
}

std::vector<TrackerView> viewsOf(const Clip& c, int frame) {
  std::vector<TrackerView> v;
  for (size_t i = 0; i < c.cameras.size(); ++i) v.push_back({c.cameras[i], c.masks[frame][i]});
  return v;
}

double meanJointErrorMm(const TrackResult& r, const std::vector<Eigen::Vector3d>& truth) {
  double sum = 0;
  for (size_t j = 0; j < truth.size(); ++j) sum += (r.joints[j] - truth[j]).norm();
  return 1000 * sum / static_cast<double>(truth.size());
}

TEST(Tracker, TheSameFramesGiveTheSameBytes) {
  const Clip& c = armClip();
  const KinematicModel model(truthAvatar().skeleton, DofSet::kPaper21);
  std::string first;
  for (int run = 0; run < 2; ++run) {
    Tracker tracker(truthAvatar());
    std::string bytes;
    for (int f = 0; f < 8; ++f) {
      msgs::Header h;
      h.set_seq(static_cast<uint64_t>(f));
      bytes += trackResultToMessage(model, tracker.track(viewsOf(c, f)), h,
                                    {"front", "left", "back", "right"})
                   .SerializeAsString();
    }
    if (run == 0) first = bytes;
    EXPECT_EQ(bytes, first);
  }
}

TEST(Tracker, APersonWhoLeavesIsLostAndFollowedAgainWhenBack) {
  const Clip& c = armClip();
  Tracker tracker(truthAvatar());
  for (int f = 0; f < 6; ++f) ASSERT_NE(tracker.track(viewsOf(c, f)).status, TrackStatus::kLost);
  // Two frame sets without anybody: LOST, the reason says why, the last good pose held.
  const TrackResult before = tracker.track(viewsOf(c, 6));
  for (int f = 7; f < 9; ++f) {
    std::vector<TrackerView> empty = viewsOf(c, f);
    for (auto& v : empty) v.mask = cv::Mat(v.mask.size(), CV_8U, cv::Scalar(0));  // new pixels
    const TrackResult r = tracker.track(empty);
    EXPECT_EQ(r.status, TrackStatus::kLost);
    EXPECT_NE(r.reason.find("is the person in view?"), std::string::npos) << r.reason;
    EXPECT_LT(meanJointErrorMm(r, before.joints), 1e-6);
  }
  // Back: followed again from the last good pose.
  for (int f = 9; f < 12; ++f) {
    const TrackResult r = tracker.track(viewsOf(c, f));
    EXPECT_EQ(r.status, TrackStatus::kTracking) << r.reason;
    EXPECT_LT(meanJointErrorMm(r, c.joints[f]), 15.0) << "frame " << f;
  }
}

TEST(Tracker, AMaskThatIsNotTheCamerasImageIsLostWithItsReason) {
  const Clip& c = armClip();
  Tracker tracker(truthAvatar());
  std::vector<TrackerView> v = viewsOf(c, 0);
  v[1].mask = cv::Mat::zeros(10, 10, CV_8U);
  TrackResult r = tracker.track(v);
  EXPECT_EQ(r.status, TrackStatus::kLost);
  EXPECT_NE(r.reason.find("view 'left': the mask is 10x10"), std::string::npos) << r.reason;
  v[1].mask = cv::Mat();
  EXPECT_EQ(tracker.track(v).status, TrackStatus::kLost);
  r = tracker.track({});
  EXPECT_EQ(r.status, TrackStatus::kLost);
  EXPECT_EQ(r.reason, "no views given");
  EXPECT_EQ(r.joints.size(), static_cast<size_t>(truthAvatar().skeleton.size()));
  // Nothing was spoiled: the next good set tracks.
  EXPECT_EQ(tracker.track(viewsOf(c, 0)).status, TrackStatus::kTracking);
}

TEST(Tracker, OneViewAndFortyOneDegreesOfFreedomTrackToo) {
  const Clip& c = armClip();
  // The paper's experiment: the front view alone, 21 DOF.
  Tracker front(truthAvatar());
  // The full model (41 DOF), four views.
  TrackerOptions full;
  full.dofs = DofSet::kFull;
  Tracker all(truthAvatar(), full);
  EXPECT_GT(all.model().numAngles(), front.model().numAngles());
  double frontMm = 0, fullMm = 0;
  for (int f = 0; f < 12; ++f) {
    const TrackResult a = front.track({viewsOf(c, f)[0]});
    ASSERT_EQ(a.correspondences.size(), 1u);
    EXPECT_NE(a.status, TrackStatus::kLost) << a.reason;
    frontMm += meanJointErrorMm(a, c.joints[f]) / 12;
    const TrackResult b = all.track(viewsOf(c, f));
    EXPECT_EQ(b.status, TrackStatus::kTracking) << b.reason;
    fullMm += meanJointErrorMm(b, c.joints[f]) / 12;
  }
  // One view does not see depth (the body slides along the view direction: measured 63 mm),
  // worse than four views, but still on the person.
  EXPECT_LT(frontMm, 90.0);
  EXPECT_LT(fullMm, 10.0);
}

TEST(Tracker, BadOptionsAreRefusedWithWhatIsWrong) {
  TrackerOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.linesPerBone = 0;
  EXPECT_NE(o.validate().message().find("linesPerBone"), std::string::npos);
  o = {};
  o.svdTruncation = 1.5;
  EXPECT_NE(o.validate().message().find("svdTruncation"), std::string::npos);
  o = {};
  o.searchPx = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.validate().isOk());
  TrackCaptureOptions c;
  c.maxFrames = 0;
  EXPECT_FALSE(c.validate().isOk());
  c = {};
  c.firstFrame = -2;
  EXPECT_FALSE(c.validate().isOk());
  // trackCapture says what is wrong with its folder and options, and tracks nothing.
  auto bad = trackCapture(stillCapture(), truthAvatar(), c);
  EXPECT_FALSE(bad.isOk());
  auto missing = trackCapture("/nonexistent/capture", truthAvatar(), {});
  ASSERT_FALSE(missing.isOk());
  EXPECT_NE(missing.status().message().find("/nonexistent/capture"), std::string::npos)
      << missing.status().message();
  TrackCaptureOptions views;
  views.views = {"front", "top"};
  auto unknown = trackCapture(stillCapture(), truthAvatar(), views);
  ASSERT_FALSE(unknown.isOk());
  EXPECT_NE(unknown.status().message().find("top"), std::string::npos)
      << unknown.status().message();
  TrackCaptureOptions late;
  late.firstFrame = 400;
  auto past = trackCapture(stillCapture(), truthAvatar(), late);
  ASSERT_FALSE(past.isOk());
  EXPECT_NE(past.status().message().find("400"), std::string::npos) << past.status().message();
}

}  // namespace
}  // namespace modelcap
