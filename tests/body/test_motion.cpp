// BVH reading/writing, retargeting of CMU- and Mixamo-style files, procedural motions.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <sstream>

#include "modelcap/body/motion.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

// ---- A tiny BVH writer for tests: joints as (name, parent, offset, channels) ---------------
struct TJ {
  std::string name;
  int parent;
  Eigen::Vector3d offset;
  std::string channels;  // e.g. "Zrotation Yrotation Xrotation"; "" for End Site
};

std::string makeBvh(const std::vector<TJ>& joints, const std::vector<std::vector<double>>& frames, double dt = 1.0 / 30) {
  std::ostringstream os;
  os << "HIERARCHY\n";
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const std::string ind(static_cast<size_t>(depth) * 2, ' ');
    const TJ& t = joints[static_cast<size_t>(j)];
    if (t.channels.empty()) {
      os << ind << "End Site\n" << ind << "{\n" << ind << "  OFFSET " << t.offset.x() << " " << t.offset.y() << " " << t.offset.z() << "\n" << ind << "}\n";
      return;
    }
    os << ind << (t.parent < 0 ? "ROOT " : "JOINT ") << t.name << "\n" << ind << "{\n";
    os << ind << "  OFFSET " << t.offset.x() << " " << t.offset.y() << " " << t.offset.z() << "\n";
    const auto ch = split(t.channels, ' ');
    os << ind << "  CHANNELS " << ch.size() << " " << t.channels << "\n";
    for (size_t c = 0; c < joints.size(); ++c)
      if (joints[c].parent == j) emit(static_cast<int>(c), depth + 1);
    os << ind << "}\n";
  };
  emit(0, 0);
  os << "MOTION\nFrames: " << frames.size() << "\nFrame Time: " << dt << "\n";
  for (const auto& f : frames) {
    for (size_t k = 0; k < f.size(); ++k) os << (k ? " " : "") << f[k];
    os << "\n";
  }
  return os.str();
}

// Channel values for a hierarchy: zeros, with named overrides (joint -> channel name -> value).
std::vector<double> frameValues(const std::vector<TJ>& joints, const std::map<std::string, std::map<std::string, double>>& set) {
  std::vector<double> v;
  for (const auto& j : joints) {
    if (j.channels.empty()) continue;
    for (const auto& c : split(j.channels, ' ')) {
      double x = 0;
      auto it = set.find(j.name);
      if (it != set.end() && it->second.count(c)) x = it->second.at(c);
      v.push_back(x);
    }
  }
  return v;
}

// A CMU-style T-pose hierarchy (figure faces +Z, left is +X, Y up), in `unit` metres per unit.
std::vector<TJ> cmuHierarchy(double unit, const std::string& prefix = "", const std::string& rot = "Zrotation Yrotation Xrotation") {
  const double u = 1.0 / unit;  // file units per metre
  auto V = [&](double x, double y, double z) -> Eigen::Vector3d { return Eigen::Vector3d(x, y, z) * u; };
  std::vector<TJ> j;
  auto add = [&](const std::string& name, int parent, Eigen::Vector3d off, std::string ch) {
    j.push_back({name.empty() ? name : prefix + name, parent, off, ch});
    return static_cast<int>(j.size()) - 1;
  };
  const int hips = add("Hips", -1, V(0, 0, 0), "Xposition Yposition Zposition " + rot);
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1.0 : -1.0;
    const std::string S = side == 0 ? "Left" : "Right";
    const int hj = add(S == "Left" ? "LHipJoint" : "RHipJoint", hips, V(0.05 * sx, -0.05, 0.02), rot);
    const int ul = add(S + "UpLeg", hj, V(0.05 * sx, -0.04, -0.02), rot);
    const int lg = add(S + "Leg", ul, V(0, -0.42, 0), rot);
    const int ft = add(S + "Foot", lg, V(0, -0.41, 0), rot);
    const int toe = add(S + "ToeBase", ft, V(0, -0.06, 0.13), rot);
    add("", toe, V(0, 0, 0.05), "");
  }
  const int lb = add("LowerBack", hips, V(0, 0.02, 0), rot);
  const int sp = add("Spine", lb, V(0, 0.12, 0), rot);
  const int sp1 = add("Spine1", sp, V(0, 0.12, 0), rot);
  const int nk = add("Neck", sp1, V(0, 0.18, 0), rot);
  const int nk1 = add("Neck1", nk, V(0, 0.06, 0), rot);
  const int hd = add("Head", nk1, V(0, 0.06, 0), rot);
  add("", hd, V(0, 0.2, 0), "");
  for (int side = 0; side < 2; ++side) {
    const double sx = side == 0 ? 1.0 : -1.0;
    const std::string S = side == 0 ? "Left" : "Right";
    const int sh = add(S + "Shoulder", sp1, V(0.03 * sx, 0.14, 0), rot);
    const int arm = add(S + "Arm", sh, V(0.16 * sx, 0, 0), rot);
    const int fa = add(S + "ForeArm", arm, V(0.30 * sx, 0, 0), rot);
    const int hand = add(S + "Hand", fa, V(0.25 * sx, 0, 0), rot);
    add("", hand, V(0.18 * sx, 0, 0), "");
  }
  return j;
}

Eigen::Vector3d jointPos(const KinematicModel& m, const Pose& p, const char* name) {
  return forwardKinematics(m, p).jointPosition(m, *m.skeleton().indexOf(name));
}

// ---- Reader ------------------------------------------------------------------------------

TEST(Bvh, ReadsKnownRotationsInAnyChannelOrder) {
  const std::vector<TJ> j = {
      {"root", -1, {1, 2, 3}, "Xposition Yposition Zposition Zrotation Xrotation Yrotation"},
      {"a", 0, {0, 10, 0}, "Xrotation Yrotation Zrotation"},
      {"b", 1, {0, 0, 5}, "Yrotation Zrotation"},
      {"b_tip", 2, {2, 0, 0}, ""},
  };
  const std::string text = makeBvh(j, {{0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0},
                                       {4, 5, 6, 90, 0, 0, 0, 0, 0, 90, 0}});
  auto r = parseBvh(text);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  const BvhData& d = *r;
  EXPECT_EQ(d.joints.size(), 4u);
  EXPECT_EQ(d.numChannels(), 11);
  EXPECT_EQ(d.numFrames(), 2);
  EXPECT_NEAR(d.frameTime, 1.0 / 30, 1e-6);
  EXPECT_TRUE(d.joints[3].endSite);
  EXPECT_EQ(d.joints[2].channels[0], BvhChannel::kYrotation);
  EXPECT_EQ(d.joints[2].firstChannel, 9);
  // Rest: offsets accumulate.
  auto g0 = d.globalTransforms(-1);
  EXPECT_TRUE(g0[3].t.isApprox(Eigen::Vector3d(3, 12, 8)));
  // Frame 1: root at (4,5,6) turned 90 deg about Z; b turned 90 deg about Y.
  auto g1 = d.globalTransforms(1);
  EXPECT_TRUE(g1[0].t.isApprox(Eigen::Vector3d(4, 5, 6)));
  // a at root + Rz(90) (0,10,0) = (-10, 0, 0).
  EXPECT_LT((g1[1].t - Eigen::Vector3d(-6, 5, 6)).norm(), 1e-9);
  // b = a + Rz(90)*(0,0,5) = a + (0,0,5); tip = b + Rz(90) Ry(90) (2,0,0) = b + Rz(90)(0,0,-2).
  EXPECT_LT((g1[2].t - Eigen::Vector3d(-6, 5, 11)).norm(), 1e-9);
  EXPECT_LT((g1[3].t - Eigen::Vector3d(-6, 5, 9)).norm(), 1e-9);
}

TEST(Bvh, WriterReaderRoundTrip) {
  const auto j = cmuHierarchy(0.01);
  std::vector<std::vector<double>> frames;
  for (int f = 0; f < 5; ++f)
    frames.push_back(frameValues(j, {{"Hips", {{"Xposition", f * 1.5}, {"Yposition", 95.0}, {"Zrotation", 3.0 * f}}},
                                     {"LeftArm", {{"Zrotation", -10.0 * f}, {"Xrotation", 2.5}}}}));
  auto a = parseBvh(makeBvh(j, frames));
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  auto b = parseBvh(formatBvh(*a));
  ASSERT_TRUE(b.isOk()) << b.status().toString();
  ASSERT_EQ(a->joints.size(), b->joints.size());
  for (size_t i = 0; i < a->joints.size(); ++i) {
    EXPECT_EQ(a->joints[i].name, b->joints[i].name);
    EXPECT_EQ(a->joints[i].parent, b->joints[i].parent);
    EXPECT_TRUE(a->joints[i].offset.isApprox(b->joints[i].offset, 1e-6));
    EXPECT_EQ(a->joints[i].channels, b->joints[i].channels);
  }
  EXPECT_LT((a->motion - b->motion).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Bvh, BrokenFilesGiveErrorsWithLineNumbers) {
  const auto j = cmuHierarchy(0.01);
  const std::string good = makeBvh(j, {frameValues(j, {}), frameValues(j, {})});
  ASSERT_TRUE(parseBvh(good).isOk());
  struct Case {
    std::string name, text, expect;
  };
  std::string badCount = good;
  badCount.replace(badCount.find("CHANNELS 3"), 10, "CHANNELS 4");
  std::string tooMany = good;
  tooMany.replace(tooMany.find("CHANNELS 3"), 10, "CHANNELS 2");
  std::string seven = good;
  seven.replace(seven.find("CHANNELS 6"), 10, "CHANNELS 7");
  std::string nonNumeric = good;
  nonNumeric.replace(nonNumeric.find("OFFSET 0 -41"), 12, "OFFSET 0 abc");
  std::string badFrame = good;
  badFrame.replace(badFrame.rfind("\n0 "), 3, "\nx ");
  std::string shortFrame = good.substr(0, good.rfind(" 0\n")) + "\n";
  const std::vector<Case> cases = {
      {"empty", "", "HIERARCHY"},
      {"truncated hierarchy", good.substr(0, good.find("LeftFoot")), "file ends"},
      {"truncated motion", good.substr(0, good.rfind("\n0 ") + 1), "truncated"},
      {"channel count too big", badCount, "not a channel name"},
      {"channel count too small", tooMany, "more than 2"},
      {"seven channels", seven, "0..6"},
      {"non-numeric offset", nonNumeric, "'abc' is not a number"},
      {"non-numeric frame", badFrame, "'x' is not a number"},
      {"short frame", shortFrame, "values, expected"},
      {"no motion", good.substr(0, good.find("MOTION")), "MOTION"},
  };
  for (const auto& c : cases) {
    auto r = parseBvh(c.text);
    ASSERT_FALSE(r.isOk()) << c.name;
    EXPECT_NE(r.status().message().find(c.expect), std::string::npos) << c.name << ": " << r.status().message();
    if (c.name != "empty") {
      EXPECT_NE(r.status().message().find("line "), std::string::npos) << c.name;
    }
  }
  // Every prefix of a valid file is handled without a crash.
  for (size_t n = 0; n < good.size(); n += 7) (void)parseBvh(good.substr(0, n)).isOk();
  EXPECT_FALSE(readBvhFile("/nonexistent/file.bvh").isOk());
}

// ---- Retargeting -------------------------------------------------------------------------

TEST(Retarget, CmuArmDownPutsTheWristBelowTheShoulder) {
  const double cmu = metresPerUnit(BvhUnits::kCmuAsf);
  const auto j = cmuHierarchy(cmu);
  const std::string text = makeBvh(
      j, {frameValues(j, {{"Hips", {{"Yposition", 0.98 / cmu}}}}),
          frameValues(j, {{"Hips", {{"Yposition", 0.98 / cmu}}}, {"LeftArm", {{"Zrotation", -80.0}}}})},
      1.0 / 120);
  auto bvh = parseBvh(text);
  ASSERT_TRUE(bvh.isOk()) << bvh.status().toString();
  for (DofSet set : {DofSet::kPaper21, DofSet::kFull}) {
    const KinematicModel m(Skeleton::capture(), set);
    RetargetReport rep;
    auto clip = retargetBvh(*bvh, m, {}, &rep);
    ASSERT_TRUE(clip.isOk()) << clip.status().toString();
    EXPECT_NEAR(rep.metresPerUnit, cmu, 1e-12);
    EXPECT_NEAR(clip->fps, 120.0, 1e-3);
    ASSERT_EQ(clip->frames.size(), 2u);
    const Pose& tpose = clip->frames[0];
    const Pose& down = clip->frames[1];
    // T-pose: arms horizontal, sideways.
    EXPECT_NEAR(jointPos(m, tpose, "l_wrist").y(), jointPos(m, tpose, "l_shoulder").y(), 0.03);
    EXPECT_GT(jointPos(m, tpose, "l_wrist").x(), jointPos(m, tpose, "l_shoulder").x() + 0.45);
    EXPECT_LT(jointPos(m, tpose, "r_wrist").x(), jointPos(m, tpose, "r_shoulder").x() - 0.45);
    // Frame 1: the left arm is down, the right one still horizontal.
    EXPECT_LT(jointPos(m, down, "l_wrist").y(), jointPos(m, down, "l_shoulder").y() - 0.45);
    EXPECT_NEAR(jointPos(m, down, "r_wrist").y(), jointPos(m, down, "r_shoulder").y(), 0.03);
    // Standing on the floor, upright.
    EXPECT_NEAR(m.rootPosition(tpose).y(), m.skeleton().joint(0).center.y(), 0.02);
    EXPECT_GT(jointPos(m, tpose, "skullbase").y(), jointPos(m, tpose, "vl5").y() + 0.4);
    EXPECT_TRUE(m.withinLimits(down));
  }
}

TEST(Retarget, MixamoNamesCentimetresAndZUp) {
  // A Mixamo-named T-pose in centimetres; frame 1 raises the left thigh forwards by 60 degrees
  // and bends the right elbow. The second variant stores the same figure Z-up.
  const auto jY = cmuHierarchy(0.01, "mixamorig:", "Xrotation Yrotation Zrotation");
  for (bool zUp : {false, true}) {
    std::vector<TJ> j = jY;
    // Y-up (x, y, z) -> Z-up (x, -z, y): up becomes +Z, forward becomes -Y.
    if (zUp)
      for (auto& t : j) t.offset = Eigen::Vector3d(t.offset.x(), -t.offset.z(), t.offset.y());
    const std::string pos = zUp ? "Zposition" : "Yposition";
    const std::string lateral = zUp ? "Yrotation" : "Zrotation";
    // Hip flexion (thigh forward) is a rotation about -X in both conventions.
    const std::string text = makeBvh(
        j, {frameValues(j, {{"mixamorig:Hips", {{pos, 92.0}}}}),
            frameValues(j, {{"mixamorig:Hips", {{pos, 92.0}}},
                            {"mixamorig:LeftUpLeg", {{"Xrotation", -60.0}}},
                            {"mixamorig:RightForeArm", {{zUp ? "Zrotation" : "Yrotation", 90.0}}}})});
    auto bvh = parseBvh(text);
    ASSERT_TRUE(bvh.isOk()) << bvh.status().toString();
    const KinematicModel m(Skeleton::capture(), DofSet::kFull);
    RetargetReport rep;
    auto clip = retargetBvh(*bvh, m, {}, &rep);
    ASSERT_TRUE(clip.isOk()) << clip.status().toString();
    EXPECT_NEAR(rep.metresPerUnit, 0.01, 1e-12) << zUp;
    for (const auto& [ours, theirs] : rep.mapping) {
      if (ours == "l_hip") {
        EXPECT_EQ(theirs, "mixamorig:LeftUpLeg");
      }
      if (ours == "vl5") {
        EXPECT_EQ(theirs, "mixamorig:Spine1");
      }
    }
    const Pose& p = clip->frames[1];
    const Eigen::Vector3d hip = jointPos(m, p, "l_hip"), knee = jointPos(m, p, "l_knee");
    EXPECT_GT(knee.z() - hip.z(), 0.3) << "zUp=" << zUp;  // thigh forwards
    EXPECT_NEAR(*m.anatomical(p, "l_hip.flexion") * 180 / M_PI, 60.0, 2.0);
    // The standing leg still points down.
    EXPECT_LT(jointPos(m, p, "r_knee").y(), jointPos(m, p, "r_hip").y() - 0.35);
    // The right forearm turned 90 degrees about the vertical: it points forwards or backwards.
    const Eigen::Vector3d fore = jointPos(m, p, "r_wrist") - jointPos(m, p, "r_elbow");
    EXPECT_GT(std::abs(fore.z()), 0.8 * fore.norm()) << fore.transpose();
    (void)lateral;
  }
}

TEST(Retarget, OwnBvhRoundTripsExactly) {
  for (RestPose rp : {RestPose::kCapture, RestPose::kNeutral}) {
    SkeletonOptions so;
    so.pose = rp;
    const KinematicModel m(Skeleton::hanim(so), DofSet::kFull);
    const MotionClip walk = walkMotion(m, {40, 25.0});
    const std::string text = formatBvh(clipToBvh(m, walk));
    auto bvh = parseBvh(text);
    ASSERT_TRUE(bvh.isOk()) << bvh.status().toString();
    EXPECT_EQ(bvh->joints[0].name, "HumanoidRoot");
    auto back = retargetBvh(*bvh, m);
    ASSERT_TRUE(back.isOk()) << back.status().toString();
    ASSERT_EQ(back->frames.size(), walk.frames.size());
    EXPECT_NEAR(back->fps, 25.0, 1e-4);
    double worst = 0;
    for (size_t f = 0; f < walk.frames.size(); ++f) {
      const FkResult a = forwardKinematics(m, walk.frames[f]), b = forwardKinematics(m, back->frames[f]);
      for (int j = 0; j < m.skeleton().size(); ++j)
        worst = std::max(worst, (a.jointPosition(m, j) - b.jointPosition(m, j)).norm());
    }
    EXPECT_LT(worst, 1e-5);
  }
}

// ---- Procedural motions ------------------------------------------------------------------

TEST(Procedural, ArmRaiseFollowsFigure7) {
  for (DofSet set : {DofSet::kPaper21, DofSet::kFull}) {
    const KinematicModel m(Skeleton::capture(), set);
    const MotionClip clip = armRaiseMotion(m);
    ASSERT_EQ(clip.frames.size(), 100u);
    EXPECT_NEAR(clip.fps, 25.0, 1e-12);
    for (const Pose& p : clip.frames) EXPECT_TRUE(m.withinLimits(p));
    // Starts and ends in the capture pose, arms above the head half-way.
    const Pose& first = clip.frames.front();
    const Pose& mid = clip.frames[50];
    EXPECT_LT(jointPos(m, first, "l_wrist").y(), jointPos(m, first, "l_shoulder").y());
    EXPECT_GT(jointPos(m, mid, "l_wrist").y(), jointPos(m, mid, "l_shoulder").y() + 0.3);
    EXPECT_GT(jointPos(m, mid, "r_wrist").y(), jointPos(m, mid, "r_shoulder").y() + 0.3);
    // In the frontal plane: the wrists stay at the shoulders' depth.
    for (const Pose& p : clip.frames) EXPECT_NEAR(jointPos(m, p, "l_wrist").z(), jointPos(m, p, "l_shoulder").z(), 1e-9);
    EXPECT_TRUE(jointPos(m, clip.frames.back(), "l_wrist").isApprox(jointPos(m, first, "l_wrist"), 1e-9));
  }
}

TEST(Procedural, WalkRunJumpAreDeterministicAndPlausible) {
  const KinematicModel m(Skeleton::capture(), DofSet::kFull);
  const MotionClip w1 = walkMotion(m), w2 = walkMotion(m);
  for (size_t f = 0; f < w1.frames.size(); ++f) {
    EXPECT_EQ(w1.frames[f].angles, w2.frames[f].angles);
    EXPECT_TRUE(w1.frames[f].root.isApprox(w2.frames[f].root, 0.0));
  }
  const double walked = m.rootPosition(w1.frames.back()).z() - m.rootPosition(w1.frames.front()).z();
  EXPECT_NEAR(walked, 1.2 * w1.duration(), 1e-9);
  const MotionClip run = runMotion(m);
  EXPECT_NEAR(m.rootPosition(run.frames.back()).z() - m.rootPosition(run.frames.front()).z(), 3.0 * run.duration(), 1e-9);
  // The feet alternate: left ankle in front at some frame, behind at another.
  double lead = 0, trail = 0;
  for (const Pose& p : w1.frames) {
    const double d = jointPos(m, p, "l_ankle").z() - jointPos(m, p, "r_ankle").z();
    lead = std::max(lead, d);
    trail = std::min(trail, d);
  }
  EXPECT_GT(lead, 0.2);
  EXPECT_LT(trail, -0.2);
  const MotionClip jump = jumpMotion(m);
  double top = -1e9, bottom = 1e9;
  for (const Pose& p : jump.frames) {
    top = std::max(top, m.rootPosition(p).y());
    bottom = std::min(bottom, m.rootPosition(p).y());
    EXPECT_TRUE(m.withinLimits(p));
  }
  const double rest = m.skeleton().joint(0).center.y();
  EXPECT_GT(top, rest + 0.25);
  EXPECT_LT(bottom, rest - 0.1);
  EXPECT_NEAR(m.rootPosition(jump.frames.back()).y(), rest, 1e-9);
}

}  // namespace
}  // namespace modelcap
