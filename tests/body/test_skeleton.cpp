#include <gtest/gtest.h>

#include <cmath>

#include "modelcap/body/skeleton.hpp"

namespace modelcap {
namespace {

TEST(Skeleton, HasTheLoa1JointsAndSegments) {
  const Skeleton s = Skeleton::neutral();
  const char* names[] = {"HumanoidRoot", "sacroiliac", "l_hip",    "l_knee",     "l_ankle",
                         "r_hip",        "r_knee",     "r_ankle",  "vl5",        "vc4",
                         "skullbase",    "l_shoulder", "l_elbow",  "l_wrist",    "r_shoulder",
                         "r_elbow",      "r_wrist"};
  EXPECT_EQ(s.size(), 17);
  for (const char* n : names) EXPECT_TRUE(s.indexOf(n).has_value()) << n;
  EXPECT_FALSE(s.indexOf("nose").has_value());
  EXPECT_EQ(s.joint(*s.indexOf("l_elbow")).segment, "l_forearm");
  EXPECT_EQ(s.joint(*s.indexOf("skullbase")).segment, "skull");
  EXPECT_EQ(*s.indexOfSegment("l_hindfoot"), *s.indexOf("l_ankle"));
  // Parents come first.
  for (int j = 0; j < s.size(); ++j) EXPECT_LT(s.joint(j).parent, j);
  EXPECT_EQ(s.joint(*s.indexOf("l_shoulder")).parent, *s.indexOf("vl5"));
  const auto kids = s.children(*s.indexOf("vl5"));
  EXPECT_EQ(kids.size(), 3u);
}

TEST(Skeleton, NeutralMatchesHAnimNominalCentres) {
  const Skeleton s = Skeleton::neutral(1.75);
  EXPECT_NEAR(s.height(), 1.75, 1e-9);
  // H-Anim 1.1 nominal centres (metres) for a figure of this size; within 2 cm.
  struct Ref {
    const char* name;
    double x, y;
  } refs[] = {{"HumanoidRoot", 0.0, 0.824}, {"l_hip", 0.0961, 0.9124}, {"l_knee", 0.104, 0.4867},
              {"l_shoulder", 0.2029, 1.4376}, {"l_elbow", 0.2014, 1.1357}, {"l_wrist", 0.1984, 0.8663},
              {"r_hip", -0.095, 0.9171}, {"vl5", 0.0028, 1.0568}};
  for (const auto& r : refs) {
    const auto c = s.joint(*s.indexOf(r.name)).center;
    EXPECT_NEAR(c.x(), r.x, 0.02) << r.name;
    EXPECT_NEAR(c.y(), r.y, 0.035) << r.name;
  }
  for (const auto& j : s.joints()) EXPECT_TRUE(j.frame.isIdentity(1e-12)) << j.name;
}

TEST(Skeleton, CapturePoseOpensArmsAndLegs) {
  const Skeleton s = Skeleton::capture(1.75);
  const auto c = [&](const char* n) { return s.joint(*s.indexOf(n)).center; };
  // Arms abducted ~40 degrees: wrist lateral of the shoulder, still below it.
  const Eigen::Vector3d arm = c("l_wrist") - c("l_shoulder");
  const double abd = std::atan2(arm.x(), -arm.y()) * 180.0 / M_PI;
  EXPECT_NEAR(abd, 40.0, 1e-6);
  const Eigen::Vector3d rarm = c("r_wrist") - c("r_shoulder");
  EXPECT_NEAR(std::atan2(-rarm.x(), -rarm.y()) * 180.0 / M_PI, 40.0, 1e-6);
  // Feet apart so the crotch shows; soles on the floor.
  EXPECT_GT(c("l_ankle").x() - c("r_ankle").x(), c("l_hip").x() - c("r_hip").x() + 0.1);
  double minY = 1e9;
  for (const auto& site : s.sites()) minY = std::min(minY, site.position.y());
  EXPECT_NEAR(minY, 0.0, 1e-12);
  // Frames follow the bones: the upper arm frame's -y is the bone direction.
  const int ls = *s.indexOf("l_shoulder");
  EXPECT_TRUE((s.joint(ls).frame * -Eigen::Vector3d::UnitY()).isApprox(s.boneDirection(ls), 1e-12));
  EXPECT_TRUE(s.joint(*s.indexOf("vl5")).frame.isIdentity(1e-12));
}

TEST(Skeleton, ScalesAndSegmentLengthsFollowStature) {
  const Skeleton a = Skeleton::neutral(1.75);
  const Skeleton b = a.scaledToHeight(1.50);
  EXPECT_NEAR(b.height(), 1.50, 1e-9);
  const int knee = *a.indexOf("l_knee");
  EXPECT_NEAR(b.segmentLength(knee) / a.segmentLength(knee), 1.5 / 1.75, 1e-12);
  // Shank 0.246 H, upper arm 0.188 H, forearm 0.145 H.
  EXPECT_NEAR(a.segmentLength(knee), 0.246 * 1.75, 0.01);
  EXPECT_NEAR(a.segmentLength(*a.indexOf("l_shoulder")), 0.188 * 1.75, 0.01);
  EXPECT_NEAR(a.segmentLength(*a.indexOf("l_elbow")), 0.145 * 1.75, 0.01);
}

TEST(Skeleton, SetCentersMovesJointsAndRealignsFrames) {
  Skeleton s = Skeleton::neutral();
  const int le = *s.indexOf("l_elbow");
  Eigen::Vector3d elbow = s.joint(le).center + Eigen::Vector3d(0.05, 0.0, 0.0);
  ASSERT_TRUE(s.setCenters({{"l_elbow", elbow}}).isOk());
  EXPECT_TRUE(s.joint(le).center.isApprox(elbow));
  const int ls = *s.indexOf("l_shoulder");
  EXPECT_FALSE(s.joint(ls).frame.isIdentity(1e-6));
  EXPECT_TRUE((s.joint(ls).frame * -Eigen::Vector3d::UnitY()).isApprox(s.boneDirection(ls), 1e-12));
  const Status bad = s.setCenters({{"l_elbowz", elbow}});
  EXPECT_FALSE(bad.isOk());
  EXPECT_NE(bad.message().find("l_elbowz"), std::string::npos);
}

}  // namespace
}  // namespace modelcap
