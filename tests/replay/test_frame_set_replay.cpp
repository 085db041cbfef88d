// Lock-step replay with --frame-sets (a frame set's images one step, worked on at once) gives
// the same outputs as one message per step, on the segment pipeline and the arm-raise bag.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "modelcap/core/strings.hpp"
#include "modelcap/replay/replay.hpp"

namespace modelcap {
namespace {

TEST(ReplayFrameSets, SegmentPipelineGivesTheSameOutputsAsOneMessagePerStep) {
  const char* path = std::getenv("PATH");
  setenv("PATH", (std::string(MODELCAP_BIN_DIR) + ":" + (path ? path : "")).c_str(), 1);
  replay::ReplayOptions o;
  o.launchFile = std::string(MODELCAP_SOURCE_DIR) + "/launch/segment_nodes.yaml";
  o.bag = std::string(MODELCAP_SOURCE_DIR) + "/bags/studio_arm_raise.mcap";
  for (const char* v : {"front", "left", "back", "right"}) {
    o.playTopics.insert(str("/camera/", v, "/image"));
    o.playTopics.insert(str("/camera/", v, "/calibration"));
    o.recordTopics.push_back(str("/silhouette/", v));
    o.recordTopics.push_back(str("/features/", v));
  }
  const std::string dir = std::filesystem::temp_directory_path().string();
  o.out = str(dir, "/modelcap-framesets-steps-", getpid(), ".mcap");
  auto steps = replay::runReplay(o);
  ASSERT_TRUE(steps.isOk()) << steps.status().message();
  const std::string one = o.out;
  o.groupFrameSets = true;
  o.out = str(dir, "/modelcap-framesets-sets-", getpid(), ".mcap");
  auto sets = replay::runReplay(o);
  ASSERT_TRUE(sets.isOk()) << sets.status().message();
  EXPECT_EQ(steps->recorded, 800u);
  EXPECT_EQ(sets->recorded, 800u);
  EXPECT_EQ(steps->played, sets->played);
  // Fewer acknowledgements are not the point; fewer steps are: 4 images per step.
  auto diff = replay::diffBags(one, o.out);
  ASSERT_TRUE(diff.isOk()) << diff.status().message();
  EXPECT_FALSE(diff->has_value()) << **diff;
  std::printf("one message per step: played in %.2f s; frame sets: %.2f s (bag: 3.96 s)\n",
              steps->playS, sets->playS);
  std::filesystem::remove(one);
  std::filesystem::remove(o.out);
}

}  // namespace
}  // namespace modelcap
