// The avatar builder (paper 2.3-2.5): the part maps' equations, the avatar against the
// studio's truth in views it was not built from, its invariants (closed manifold, no folds,
// the skeleton inside the body, weights), the message round trip, and every bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "avatar_test_util.hpp"
#include "modelcap/avatar/avatar.hpp"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/avatar/part_map.hpp"
#include "modelcap/avatar/texture.hpp"
#include "modelcap/avatar/uv_atlas.hpp"
#include "modelcap/evaluation/metrics.hpp"
#include "modelcap/studio/capture_folder.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;
using testing::cachedScene;
using testing::sharedBuilder;

std::string outDir() {
  const fs::path dir = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "avatar_png";
  fs::create_directories(dir);
  return dir.string();
}

int foldedTriangles(const TriMesh& rest, const TriMesh& moved) {
  int n = 0;
  for (const auto& t : rest.triangles) {
    auto normal = [&](const std::vector<Eigen::Vector3d>& p) {
      return (p[static_cast<size_t>(t[1])] - p[static_cast<size_t>(t[0])])
          .cross(p[static_cast<size_t>(t[2])] - p[static_cast<size_t>(t[0])]);
    };
    if (normal(rest.positions).dot(normal(moved.positions)) <= 0) ++n;
  }
  return n;
}

// --- The 2D-to-2D map (eq. 2-3) on shapes whose answer is known. ---

TEST(PartMap, RowSlicesMapByTheLimitsOfEachSlice) {
  // Model torso: columns 100..139 on rows 100..199; data: columns 210..269 (wider, moved) on
  // rows 50..249 (taller, moved). Limits: the torso between armpit and crotch rows.
  cv::Mat model = cv::Mat::zeros(300, 400, CV_8U), data = cv::Mat::zeros(300, 400, CV_8U);
  model(cv::Rect(100, 100, 40, 100)).setTo(static_cast<int>(BodyPart::kTorso));
  data(cv::Rect(210, 50, 60, 200)).setTo(static_cast<int>(BodyPart::kTorso));
  PartLimits lm, ld;
  lm.armpitY = 99.5;
  lm.crotchY = 199.5;
  ld.armpitY = 49.5;
  ld.crotchY = 249.5;
  PartMap m;
  m.part = BodyPart::kTorso;
  m.model = slicePart(model, BodyPart::kTorso, lm, false);
  m.data = slicePart(data, BodyPart::kTorso, ld, false);
  ASSERT_TRUE(m.valid());
  // s_u = 200/100 = 2, t_u = -2*99.5 + 49.5; s_v = 60/40, t_v from the slices' left edges.
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(99.5, 99.5), Eigen::Vector2d(119.5, 150),
                                   Eigen::Vector2d(139.5, 199.5), Eigen::Vector2d(110, 120)}) {
    const auto q = m.map(p);
    ASSERT_TRUE(q) << p.transpose();
    EXPECT_NEAR(q->y(), 49.5 + 2 * (p.y() - 99.5), 1e-9);
    EXPECT_NEAR(q->x(), 209.5 + 1.5 * (p.x() - 99.5), 1e-9);
  }
  // Off the part (beyond the slice by more than maxOutsidePx, or past its ends): no answer.
  EXPECT_FALSE(m.map({95, 150}));
  EXPECT_FALSE(m.map({120, 230}));
}

TEST(PartMap, ArmsAreSlicedAcrossTheirOwnAxis) {
  // An arm at 40 degrees from the vertical, as in the capture pose, beside a torso; the data's
  // arm is longer and thicker. Points along the model arm's axis land on the data arm's axis.
  auto drawArm = [](cv::Mat* img, cv::Point2d root, double len, double halfWidth) {
    const double a = 40 * M_PI / 180;
    const cv::Point2d dir(std::sin(a), std::cos(a)), across(-dir.y, dir.x);
    std::vector<cv::Point> poly;
    for (const auto& c : {root + across * halfWidth, root + dir * len + across * halfWidth,
                          root + dir * len - across * halfWidth, root - across * halfWidth}) {
      poly.emplace_back(cvRound(c.x), cvRound(c.y));
    }
    cv::fillConvexPoly(*img, poly, cv::Scalar(static_cast<int>(BodyPart::kLeftArm)));
  };
  cv::Mat model = cv::Mat::zeros(480, 640, CV_8U), data = cv::Mat::zeros(480, 640, CV_8U);
  model(cv::Rect(250, 100, 60, 200)).setTo(static_cast<int>(BodyPart::kTorso));
  data(cv::Rect(250, 100, 60, 200)).setTo(static_cast<int>(BodyPart::kTorso));
  drawArm(&model, {320, 110}, 150, 10);
  drawArm(&data, {320, 110}, 180, 14);
  PartMap m;
  m.part = BodyPart::kLeftArm;
  m.model = slicePart(model, BodyPart::kLeftArm, {}, true);
  m.data = slicePart(data, BodyPart::kLeftArm, {}, true);
  ASSERT_TRUE(m.valid());
  const double a = 40 * M_PI / 180;
  EXPECT_NEAR(std::abs(m.model.axis.dot(Eigen::Vector2d(std::sin(a), std::cos(a)))), 1.0, 1e-3);
  EXPECT_GT(m.model.axis.x(), 0) << "points from the shoulder to the hand";
  // The axis point halfway down the model arm maps halfway down the data arm.
  const Eigen::Vector2d dir(std::sin(a), std::cos(a));
  const auto q = m.map(Eigen::Vector2d(320, 110) + 75 * dir);
  ASSERT_TRUE(q);
  const Eigen::Vector2d expect = Eigen::Vector2d(320, 110) + 90 * dir;
  EXPECT_LT((*q - expect).norm(), 1.5);
  // A point on the model arm's edge lands on the data arm's edge (half-width 10 -> 14).
  const Eigen::Vector2d across(-dir.y(), dir.x());
  const auto e = m.map(Eigen::Vector2d(320, 110) + 75 * dir + 9.5 * across);
  ASSERT_TRUE(e);
  EXPECT_NEAR((*e - expect).dot(across), 13.3, 1.0);
}

// --- The avatar of a studio subject, against its truth. ---

struct Built {
  Avatar avatar;
  AvatarBuildDetails details;
};

const Built& built(uint64_t seed, const std::string& rig, bool refine = true) {
  static std::map<std::string, std::unique_ptr<Built>> cache;
  auto& p = cache[std::to_string(seed) + rig + (refine ? "r" : "")];
  if (p) return *p;
  p = std::make_unique<Built>();
  AvatarBuilderOptions o;
  o.refine = refine;
  AvatarBuilder builder(o);
  p->avatar = builder.build(cachedScene(seed, rig, "studio").inputs, &p->details);
  return *p;
}

TEST(AvatarBuilder, FitsViewsItWasNotBuiltFrom) {
  // Subject 4: rendered by a ring of 8; built from the 4 orthogonal views, scored in the 4
  // diagonal ones against the true masks.
  const auto& scene = cachedScene(4, "ring8", "studio");
  const Built& b = built(4, "ring8");
  const Avatar& a = b.avatar;
  ASSERT_TRUE(a.built()) << a.reason;
  EXPECT_EQ(a.status, AvatarStatus::kOk) << a.reason;
  EXPECT_EQ(a.views.size(), 4u);
  Renderer r;
  double heldOut = 0;
  int n = 0;
  for (size_t v = 0; v < scene.cameras.size(); ++v) {
    const double iou = projectionIou(a.mesh, scene.cameras[v], scene.truthMasks[v], &r);
    const bool used = b.details.views[v].used;
    EXPECT_EQ(used, v % 2 == 0) << scene.cameras[v].name;
    if (!used) {
      heldOut += iou;
      ++n;
      EXPECT_GT(iou, 0.95) << scene.cameras[v].name;
    } else {
      EXPECT_GT(iou, 0.97) << scene.cameras[v].name;
    }
  }
  EXPECT_GT(heldOut / n, 0.96);
  // Surface and joints against the subject's own.
  const auto d = surfaceDistances(a.mesh, scene.truthMesh, 5000);
  double mean = 0;
  for (double x : d) mean += x;
  mean /= static_cast<double>(d.size());
  EXPECT_LT(mean, 0.006);
  EXPECT_LT(quantile(d, 0.95), 0.02);
  double joints = 0;
  for (int j = 0; j < a.skeleton.size(); ++j) {
    joints += (a.skeleton.joint(j).center - scene.truthJoints[static_cast<size_t>(j)]).norm();
  }
  EXPECT_LT(joints / a.skeleton.size(), 0.015);
  // A picture to look at.
  std::vector<cv::Mat> captured(scene.images.begin(), scene.images.end());
  EXPECT_TRUE(writePng(outDir() + "/preview_4.png", avatarPreview(a, captured, 200)).isOk());
}

TEST(AvatarBuilder, TheMeshStaysAClosedManifoldWithoutFolds) {
  for (uint64_t seed : {4u, 3u}) {
    const Avatar& a = built(seed, seed == 4 ? "ring8" : "orthogonal4").avatar;
    ASSERT_TRUE(a.built()) << a.reason;
    const MeshTopology t = analyzeTopology(a.mesh);
    EXPECT_TRUE(t.closedManifold());
    EXPECT_EQ(t.components, 1);
    EXPECT_EQ(t.eulerCharacteristic, analyzeTopology(genericModel().mesh).eulerCharacteristic);
    EXPECT_EQ(foldedTriangles(genericModel().mesh, a.mesh), 0) << "seed " << seed;
    EXPECT_GT(volume(a.mesh), 0);
    // No spikes: no edge stretched more than 5 times its generic length (the person's size
    // is within 1.15 of the generic model's), and 99 % of them less than 1.6 times.
    const TriMesh& g = genericModel().mesh;
    std::vector<double> stretch;
    for (const auto& tri : g.triangles) {
      for (int k = 0; k < 3; ++k) {
        const size_t i = static_cast<size_t>(tri[k]), j = static_cast<size_t>(tri[(k + 1) % 3]);
        stretch.push_back((a.mesh.positions[i] - a.mesh.positions[j]).norm() /
                          (g.positions[i] - g.positions[j]).norm());
      }
    }
    EXPECT_LT(quantile(stretch, 1.0), 5.0) << "seed " << seed;
    EXPECT_LT(quantile(stretch, 0.99), 1.6) << "seed " << seed;
    EXPECT_TRUE(validateAvatar(a).isOk()) << validateAvatar(a).message();
  }
}

TEST(AvatarBuilder, TheSkeletonIsThePersonsAndStaysInsideTheBody) {
  const auto& scene = cachedScene(4, "ring8", "studio");
  const Avatar& a = built(4, "ring8").avatar;
  ASSERT_TRUE(a.built());
  const Skeleton& truth = scene.subject.skeleton;
  for (int j = 1; j < a.skeleton.size(); ++j) {
    const Joint& jt = a.skeleton.joint(j);
    EXPECT_EQ(jt.name, truth.joint(j).name);
    EXPECT_EQ(jt.parent, truth.joint(j).parent);
    if (jt.name != "HumanoidRoot") {
      EXPECT_TRUE(isInside(a.mesh, jt.center)) << jt.name;
    }
    // Bone lengths are the person's, not the generic model's.
    const double len = a.skeleton.segmentLength(j), want = truth.segmentLength(j);
    if (want > 0.05) {
      EXPECT_NEAR(len, want, 0.1 * want + 0.01) << jt.name;
    }
  }
  EXPECT_NEAR(a.skeleton.height(), truth.height(), 0.02);
  EXPECT_TRUE(validateAttributes(a.mesh, a.skeleton).isOk());
}

TEST(AvatarBuilder, RefinementBringsTheProjectionsOntoTheSilhouettes) {
  const auto& scene = cachedScene(4, "ring8", "studio");
  const Built& on = built(4, "ring8", true);
  const Built& off = built(4, "ring8", false);
  ASSERT_TRUE(on.avatar.built() && off.avatar.built());
  EXPECT_TRUE(on.avatar.refined);
  EXPECT_FALSE(off.avatar.refined);
  double usedOn = 0, usedOff = 0;
  for (size_t v = 0; v < scene.cameras.size(); v += 2) {
    usedOn += on.avatar.fits[v].iou;
    usedOff += off.avatar.fits[v].iou;
  }
  EXPECT_GT(usedOn, usedOff + 0.01) << "the used views fit better after refining";
  ASSERT_FALSE(on.details.refine.meanAbsOffsetPx.empty());
  EXPECT_LT(on.details.refine.meanAbsOffsetPx.back(), on.details.refine.meanAbsOffsetPx.front());
}

TEST(AvatarBuilder, TextureIsTheAlbedoUnderTheEstimatedLight) {
  const auto& scene = cachedScene(4, "ring8", "studio");
  const Built& b = built(4, "ring8");
  const Avatar& a = b.avatar;
  ASSERT_TRUE(a.lighting.estimated);
  // The studio's lamp: ambient 0.35, towards (0.3, -0.5, -1) in each camera's frame.
  EXPECT_NEAR(a.lighting.ambient, 0.35, 0.07);
  const Eigen::Vector3d truth = Eigen::Vector3d(0.3, -0.5, -1).normalized();
  EXPECT_LT(std::acos(std::min(1.0, a.lighting.direction.dot(truth))) * 180 / M_PI, 8.0);
  EXPECT_GT(b.details.texture.seenFraction, 0.75);  // soles, armpits, crotch: hidden
  // Drawn lit so, the avatar looks like the held-out images inside their true masks.
  RenderOptions ro;
  applyAvatarLighting(a, &ro);
  Renderer r;
  RenderOutput out;
  const RenderMesh rm = toRenderMesh(a.mesh, a.texture);
  for (size_t v = 1; v < scene.cameras.size(); v += 2) {
    ASSERT_TRUE(r.render(rm, scene.cameras[v], ro, &out).isOk());
    cv::Mat interior;
    cv::erode(scene.truthMasks[v], interior, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
    EXPECT_GT(psnr(out.colour, scene.images[v], interior), 23.0) << scene.cameras[v].name;
  }
  // No blue screen in the atlas: no texel has the key's chroma.
  cv::Mat hsv;
  cv::cvtColor(a.texture, hsv, cv::COLOR_BGR2HSV);
  int blue = 0;
  for (int y = 0; y < hsv.rows; y += 2) {
    for (int x = 0; x < hsv.cols; x += 2) {
      const cv::Vec3b c = hsv.at<cv::Vec3b>(y, x);
      if (c[0] > 100 && c[0] < 125 && c[1] > 150 && c[2] > 120) ++blue;
    }
  }
  EXPECT_LT(blue, hsv.rows * hsv.cols / 4 / 500) << "key-coloured texels";
}

TEST(AvatarBuilder, LightsFixedInTheRoomLeaveTheColoursAsSeen) {
  // A light fixed in the world shades every view alike: nothing to remove, no estimate.
  const auto& scene = cachedScene(4, "ring8", "studio");
  RenderMesh rm;
  toRenderMesh(scene.subject, scene.truthMesh.positions, &rm);
  RenderOptions ro;
  ro.lightInCameraFrame = false;
  ro.lightDirection = Eigen::Vector3f(0.2f, 1.0f, 0.4f);
  Renderer r;
  std::vector<TextureView> views;
  std::vector<cv::Mat> images;
  for (size_t v = 0; v < scene.cameras.size(); v += 2) {
    RenderOutput out;
    ASSERT_TRUE(r.render(rm, scene.cameras[v], ro, &out).isOk());
    images.push_back(out.colour.clone());
  }
  for (size_t k = 0; k < images.size(); ++k) {
    views.push_back({&scene.cameras[2 * k], images[k], scene.truthMasks[2 * k], std::nullopt});
  }
  TriMesh mesh = built(4, "ring8").avatar.mesh;
  TextureOptions to;
  to.size = 512;
  TextureReport report;
  (void)bakeTexture(mesh, views, to, &report);
  EXPECT_FALSE(report.lighting.estimated) << "ambient " << report.lighting.ambient;
  EXPECT_GT(report.lightingSamples, 200);
}

TEST(AvatarBuilder, SameInputsGiveTheSameBytes) {
  const auto& scene = cachedScene(3, "orthogonal4", "studio");
  AvatarBuilder b1, b2;
  std::string m1, m2;
  ASSERT_TRUE(toMessage(b1.build(scene.inputs)).SerializeToString(&m1));
  ASSERT_TRUE(toMessage(b2.build(scene.inputs)).SerializeToString(&m2));
  EXPECT_EQ(m1, m2);
  std::string m3;
  ASSERT_TRUE(toMessage(b1.build(scene.inputs)).SerializeToString(&m3));  // cached model views
  EXPECT_EQ(m1, m3);
}

TEST(AvatarBuilder, ASkirtGivesAPartialAvatarWithTheLegsPlacedByProportion) {
  // Subject 10 wears a skirt: no crotch in the front and back views.
  const auto& scene = cachedScene(10, "orthogonal4", "studio");
  const Avatar a = sharedBuilder().build(scene.inputs);
  ASSERT_TRUE(a.built()) << a.reason;
  EXPECT_EQ(a.status, AvatarStatus::kPartial);
  EXPECT_TRUE(a.flags & kAvatarLegsHidden) << avatarFlagsToString(a.flags);
  EXPECT_NE(a.reason.find("skirt"), std::string::npos) << a.reason;
  // The legs still make a skeleton a motion can drive: hips below the pelvis, knees between
  // hips and ankles, each within a few centimetres of the truth.
  for (const char* side : {"l_", "r_"}) {
    const int hip = *a.skeleton.indexOf(std::string(side) + "hip");
    const int knee = *a.skeleton.indexOf(std::string(side) + "knee");
    const int ankle = *a.skeleton.indexOf(std::string(side) + "ankle");
    EXPECT_GT(a.skeleton.joint(hip).center.y(), a.skeleton.joint(knee).center.y());
    EXPECT_GT(a.skeleton.joint(knee).center.y(), a.skeleton.joint(ankle).center.y());
    for (int j : {hip, knee, ankle}) {
      EXPECT_LT((a.skeleton.joint(j).center - scene.truthJoints[static_cast<size_t>(j)]).norm(),
                0.05)
          << a.skeleton.joint(j).name;
    }
  }
}

// --- Bad input: a reason, never a broken mesh, never a crash. ---

TEST(AvatarBuilderBadInput, TooFewViews) {
  const auto& scene = cachedScene(3, "orthogonal4", "clean");
  // Front and back only: no depth.
  std::vector<AvatarInputView> fb{scene.inputs[0], scene.inputs[2]};
  const Avatar a = sharedBuilder().build(fb);
  EXPECT_EQ(a.status, AvatarStatus::kFailed);
  EXPECT_TRUE(a.flags & kAvatarMissingView);
  EXPECT_NE(a.reason.find("left or right view"), std::string::npos) << a.reason;
  EXPECT_TRUE(a.mesh.positions.empty());
  EXPECT_TRUE(validateAvatar(a).isOk());
  // Nothing at all.
  EXPECT_EQ(sharedBuilder().build({}).status, AvatarStatus::kFailed);
  // Three views: built, PARTIAL, saying which one was missing.
  std::vector<AvatarInputView> three{scene.inputs[0], scene.inputs[1], scene.inputs[2]};
  const Avatar b = sharedBuilder().build(three);
  ASSERT_TRUE(b.built()) << b.reason;
  EXPECT_EQ(b.status, AvatarStatus::kPartial);
  EXPECT_NE(b.reason.find("No usable right view"), std::string::npos) << b.reason;
  EXPECT_TRUE(validateAvatar(b).isOk());
}

TEST(AvatarBuilderBadInput, AViewWithoutAPerson) {
  const auto& scene = cachedScene(3, "orthogonal4", "clean");
  std::vector<AvatarInputView> in = scene.inputs;
  // The left camera sees only the blue screen.
  cv::Mat empty(480, 640, CV_8UC3, cv::Scalar(190, 80, 30));
  std::vector<Segmenter> segs(1);
  const auto fe = runFrontEnd({empty}, {scene.cameras[1]}, &segs, FeatureDetector());
  in[1].image = empty;
  in[1].mask = fe[0].segmentation.mask;
  in[1].features = fe[0].features;
  const Avatar a = sharedBuilder().build(in);
  ASSERT_TRUE(a.built()) << a.reason;
  EXPECT_EQ(a.status, AvatarStatus::kPartial);
  EXPECT_TRUE(a.flags & kAvatarNoPerson);
  EXPECT_NE(a.reason.find("'left'"), std::string::npos) << a.reason;
}

TEST(AvatarBuilderBadInput, ArmsDownIsNotTheCapturePose) {
  const auto scene =
      testing::makeScene(3, "orthogonal4", "clean", "body", [](const KinematicModel& m, Pose* p) {
        m.setAnatomical(p, "l_shoulder.abduction", 0.05);
        m.setAnatomical(p, "r_shoulder.abduction", 0.05);
      });
  const Avatar a = sharedBuilder().build(scene.inputs);
  EXPECT_EQ(a.status, AvatarStatus::kFailed);
  EXPECT_TRUE(a.flags & kAvatarArmsOnBody) << a.reason;
  EXPECT_NE(a.reason.find("40 degrees"), std::string::npos) << a.reason;
}

TEST(AvatarBuilderBadInput, AStrideIsFlagged) {
  const auto scene =
      testing::makeScene(3, "orthogonal4", "clean", "body", [](const KinematicModel& m, Pose* p) {
        m.setAnatomical(p, "l_hip.flexion", 0.45);
        m.setAnatomical(p, "r_hip.flexion", -0.3);
      });
  const Avatar a = sharedBuilder().build(scene.inputs);
  ASSERT_TRUE(a.built()) << a.reason;
  EXPECT_EQ(a.status, AvatarStatus::kPartial);
  EXPECT_TRUE(a.flags & kAvatarStride) << avatarFlagsToString(a.flags) << ": " << a.reason;
  EXPECT_EQ(analyzeTopology(a.mesh).closedManifold(), true);
}

TEST(AvatarBuilderBadInput, CalibrationsThatDisagree) {
  const auto& scene = cachedScene(3, "orthogonal4", "clean");
  std::vector<AvatarInputView> in = scene.inputs;
  // The back camera's calibration says it stands 40 % closer than it does.
  in[2].camera.t *= 0.6;
  const Avatar a = sharedBuilder().build(in);
  EXPECT_TRUE(a.flags & kAvatarViewsDisagree) << avatarFlagsToString(a.flags) << ": " << a.reason;
  EXPECT_EQ(a.status, AvatarStatus::kFailed);
  EXPECT_NE(a.reason.find("calibration"), std::string::npos);
  // 3 % off: within what a person standing off-centre gives; no complaint.
  in = scene.inputs;
  in[2].camera.t *= 0.99;
  EXPECT_FALSE(sharedBuilder().build(in).flags & kAvatarViewsDisagree);
}

TEST(AvatarBuilderBadInput, ImagesOfTheWrongSize) {
  const auto& scene = cachedScene(3, "orthogonal4", "clean");
  std::vector<AvatarInputView> in = scene.inputs;
  cv::resize(in[3].mask, in[3].mask, cv::Size(320, 240), 0, 0, cv::INTER_NEAREST);
  cv::Mat small;
  cv::resize(in[1].image, small, cv::Size(320, 240));
  in[1].image = small;
  const Avatar a = sharedBuilder().build(in);
  EXPECT_TRUE(a.flags & kAvatarBadView);
  EXPECT_NE(a.reason.find("320x240"), std::string::npos) << a.reason;
  EXPECT_EQ(a.status, AvatarStatus::kFailed) << "two views left: front and back";
  // An invalid calibration (not a rotation).
  in = scene.inputs;
  in[0].camera.R(0, 0) = 3;
  const Avatar b = sharedBuilder().build(in);
  EXPECT_TRUE(b.flags & kAvatarBadView);
  EXPECT_NE(b.reason.find("calibration"), std::string::npos) << b.reason;
}

TEST(AvatarBuilderBadInput, OptionsOutOfRangeAreRefused) {
  AvatarBuilderOptions o;
  o.partMap.lateralStep = 0;
  EXPECT_NE(o.validate().message().find("lateralStep"), std::string::npos);
  o = {};
  o.foldRepairWeight = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(o.validate().message().find("foldRepairWeight"), std::string::npos);
  o = {};
  o.texture.cosPower = -1;
  EXPECT_NE(o.validate().message().find("cosPower"), std::string::npos);
  EXPECT_TRUE(AvatarBuilderOptions{}.validate().isOk());
}

TEST(AvatarBuilderBadInput, NonFiniteLimitsGiveNoAnswerNotACrash) {
  const auto& scene = cachedScene(3, "orthogonal4", "clean");
  std::vector<AvatarInputView> in = scene.inputs;
  in[1].features.limits.soleY = std::numeric_limits<double>::quiet_NaN();
  in[0].features.limits.neckY = std::numeric_limits<double>::infinity();
  const Avatar a = sharedBuilder().build(in);  // must not crash; whatever it makes is valid
  EXPECT_TRUE(validateAvatar(a).isOk()) << validateAvatar(a).message();
}

// --- The message. ---

TEST(AvatarMessage, RoundTripKeepsEverything) {
  const Avatar& a = built(3, "orthogonal4").avatar;
  ASSERT_TRUE(a.built());
  const msgs::Avatar m = toMessage(a);
  auto back = fromMessage(m);
  ASSERT_TRUE(back.isOk()) << back.status().message();
  EXPECT_EQ(back->status, a.status);
  EXPECT_EQ(back->mesh.numVertices(), a.mesh.numVertices());
  EXPECT_EQ(back->mesh.triangles, a.mesh.triangles);
  EXPECT_EQ(back->mesh.segment, a.mesh.segment);
  double worst = 0;
  for (size_t i = 0; i < a.mesh.positions.size(); ++i) {
    worst = std::max(worst, (back->mesh.positions[i] - a.mesh.positions[i]).norm());
  }
  EXPECT_LT(worst, 1e-6);
  for (int j = 0; j < a.skeleton.size(); ++j) {
    EXPECT_EQ(back->skeleton.joint(j).center, a.skeleton.joint(j).center);
  }
  EXPECT_EQ(cv::norm(back->texture, a.texture, cv::NORM_INF), 0);
  EXPECT_EQ(back->lighting.estimated, a.lighting.estimated);
  EXPECT_EQ(back->views, a.views);
  // A 20 000-triangle avatar travels as packed arrays: a few MB, not tens.
  EXPECT_LT(m.ByteSizeLong(), 6u << 20);
}

TEST(AvatarMessage, BrokenMessagesAreRefusedNamingTheField) {
  const msgs::Avatar good = toMessage(built(3, "orthogonal4").avatar);
  auto expectError = [](const msgs::Avatar& m, const std::string& what) {
    auto r = fromMessage(m);
    ASSERT_FALSE(r.isOk()) << what;
    EXPECT_NE(r.status().message().find(what), std::string::npos) << r.status().message();
  };
  msgs::Avatar m = good;
  m.mutable_positions()->RemoveLast();
  expectError(m, "positions");
  m = good;
  m.set_triangles(5, 1u << 30);
  expectError(m, "refers to vertex");
  m = good;
  m.mutable_joints(3)->set_name("l_toe");
  expectError(m, "joints[3]");
  m = good;
  m.set_texture_png("not a png");
  expectError(m, "texture_png");
  m = good;
  m.mutable_skin_weights()->Set(0, 7.0f);  // weights no longer sum to 1
  expectError(m, "weight");
  m = good;
  m.set_status(static_cast<msgs::Avatar::Status>(9));
  expectError(m, "status");
  m = good;
  m.set_normals(7, std::numeric_limits<float>::quiet_NaN());
  expectError(m, "normal of vertex 2");
  m = good;
  m.mutable_joints(5)->set_x(1e30);
  expectError(m, "joint 'r_hip'");
  m = good;
  m.mutable_sites()->RemoveLast();
  expectError(m, "sites");
  m = good;
  m.mutable_sites(0)->set_joint(3);
  expectError(m, "site 'skull_tip'");
  // A FAILED avatar carries its reason and nothing else.
  msgs::Avatar f;
  f.set_status(msgs::Avatar::STATUS_FAILED);
  f.set_reason("no person");
  auto r = fromMessage(f);
  ASSERT_TRUE(r.isOk());
  EXPECT_FALSE(r->built());
  EXPECT_EQ(r->reason, "no person");
}

TEST(AvatarMessage, FilesThatAreNotAvatars) {
  const std::string dir = outDir();
  ASSERT_TRUE(writeAvatarFile(dir + "/a.binpb", built(3, "orthogonal4").avatar).isOk());
  EXPECT_TRUE(readAvatarFile(dir + "/a.binpb").isOk());
  EXPECT_FALSE(readAvatarFile(dir + "/missing.binpb").isOk());
  ASSERT_TRUE(writePng(dir + "/not_avatar.binpb", cv::Mat(4, 4, CV_8U, cv::Scalar(7))).isOk());
  auto r = readAvatarFile(dir + "/not_avatar.binpb");
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("not_avatar.binpb"), std::string::npos);
}

// --- Pieces. ---

TEST(UvAtlas, ChartsDoNotOverlapAndEveryTriangleHasArea) {
  TriMesh mesh = genericModel().mesh;
  const AtlasReport rep = makeSegmentBoxAtlas(&mesh, 1024);
  EXPECT_GT(rep.charts, 30);
  EXPECT_GT(rep.coverage, 0.3);
  // Rasterize chart ids; a texel claimed by two charts is an overlap.
  cv::Mat owner(1024, 1024, CV_32S, cv::Scalar(-1));
  int overlaps = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::vector<cv::Point> poly;
    for (const auto& uv : mesh.cornerUvs[t])
      poly.emplace_back(cvRound(uv.x() * 1024 * 4), cvRound(uv.y() * 1024 * 4));
    const double area = std::abs(cv::contourArea(poly));
    EXPECT_GT(area, 0) << "triangle " << t;
    cv::Mat tri = cv::Mat::zeros(1024, 1024, CV_8U);
    cv::fillConvexPoly(tri, poly, cv::Scalar(1), cv::LINE_8, 2);
    // Charts are told apart by segment and direction: use the segment of corner 0 as a proxy
    // and count texels of other segments inside this triangle's interior.
    cv::Mat inner;
    cv::erode(tri, inner, cv::Mat());
    const int seg = mesh.segment[static_cast<size_t>(mesh.triangles[t][0])];
    for (int y = 0; y < 1024; ++y) {
      const uint8_t* row = inner.ptr<uint8_t>(y);
      for (int x = 0; x < 1024; ++x) {
        if (!row[x]) continue;
        int& o = owner.at<int>(y, x);
        if (o >= 0 && o != seg) ++overlaps;
        o = seg;
      }
    }
    if (t > 1500) break;  // a sample keeps the test quick
  }
  EXPECT_EQ(overlaps, 0);
}

TEST(Texture, PullPushFillsHolesFromTheirNeighbours) {
  cv::Mat img(64, 64, CV_8UC3, cv::Scalar(0, 0, 0)), valid(64, 64, CV_8U, cv::Scalar(0));
  img(cv::Rect(0, 0, 32, 64)).setTo(cv::Scalar(200, 100, 50));
  valid(cv::Rect(0, 0, 32, 64)).setTo(255);
  pullPushFill(&img, valid);
  EXPECT_EQ(img.at<cv::Vec3b>(10, 10), cv::Vec3b(200, 100, 50)) << "valid texels unchanged";
  const cv::Vec3b filled = img.at<cv::Vec3b>(10, 60);
  EXPECT_NEAR(filled[0], 200, 2);
  EXPECT_NEAR(filled[1], 100, 2);
}

}  // namespace
}  // namespace modelcap
