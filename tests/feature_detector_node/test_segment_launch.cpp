// launch/segment.yaml and launch/segment_nodes.yaml load with the built executables, start the
// nodes downstream first and pass the arguments on.
#include <gtest/gtest.h>

#include <algorithm>

#include "modelcap/launch/launch_file.hpp"

namespace modelcap {
namespace {

const std::string kLaunch = std::string(MODELCAP_SOURCE_DIR) + "/launch/";

LoadOptions withBuiltExecutables() {
  LoadOptions o;
  o.binDirs = {MODELCAP_BIN_DIR};
  o.searchPath = false;
  o.getEnv = [](const std::string&) { return std::nullopt; };
  return o;
}

std::string param(const NodeSpec& n, const std::string& name) {
  for (const auto& [k, v] : n.parameters)
    if (k == name) return v;
  return "(unset)";
}

TEST(SegmentLaunch, CameraSegmenterFeatureDetectorDownstreamFirst) {
  auto plan = loadLaunchFile(kLaunch + "segment.yaml", {}, withBuiltExecutables());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  ASSERT_EQ(plan->nodes.size(), 3u);
  EXPECT_EQ(plan->nodes[0].executable, "modelcap-feature-detector");
  EXPECT_EQ(plan->nodes[1].executable, "modelcap-segmenter");
  EXPECT_EQ(plan->nodes[2].executable, "modelcap-camera");
  for (const auto& n : plan->nodes) {
    EXPECT_FALSE(n.executablePath.empty()) << n.executable;
    EXPECT_EQ(param(n, "views"), "front,left,back,right") << n.name;
  }
  const NodeSpec& cam = plan->nodes[2];
  EXPECT_EQ(param(cam, "source"), "studio");
  EXPECT_EQ(param(cam, "subject"), "1");
  EXPECT_EQ(param(cam, "motion"), "still");
  EXPECT_EQ(param(cam, "wait_for_subscribers"), "6");
}

TEST(SegmentLaunch, ArgumentsReachTheNodes) {
  auto args = parseLaunchArgs(
      {"source:=folder", "path:=/data/cap", "views:=front,back", "image_subscribers:=2"});
  ASSERT_TRUE(args.isOk());
  auto plan = loadLaunchFile(kLaunch + "segment.yaml", *args, withBuiltExecutables());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  ASSERT_EQ(plan->nodes.size(), 3u);
  for (const auto& n : plan->nodes) EXPECT_EQ(param(n, "views"), "front,back") << n.name;
  EXPECT_EQ(param(plan->nodes[2], "source"), "folder");
  EXPECT_EQ(param(plan->nodes[2], "path"), "/data/cap");
  EXPECT_EQ(param(plan->nodes[2], "wait_for_subscribers"), "2");
}

TEST(SegmentLaunch, TheReplayGraphHasNoCamera) {
  auto plan = loadLaunchFile(kLaunch + "segment_nodes.yaml", {}, withBuiltExecutables());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  ASSERT_EQ(plan->nodes.size(), 2u);
  EXPECT_EQ(plan->nodes[0].executable, "modelcap-feature-detector");
  EXPECT_EQ(plan->nodes[1].executable, "modelcap-segmenter");
}

}  // namespace
}  // namespace modelcap
