// The example launch files in launch/examples/ load (in validation mode: the nodes they
// name may not be built in this tree) and print.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "modelcap/launch/launch_file.hpp"

namespace modelcap {
namespace {

const std::string kExamples = std::string(MODELCAP_SOURCE_DIR) + "/launch/examples";

LoadOptions validationOptions() {
  LoadOptions o;
  o.requireExecutables = false;
  o.getEnv = [](const std::string&) { return std::nullopt; };
  return o;
}

TEST(Examples, EveryExampleLoadsAndPrints) {
  int count = 0;
  for (const auto& e : std::filesystem::directory_iterator(kExamples)) {
    if (e.path().extension() != ".yaml") continue;
    ++count;
    auto plan = loadLaunchFile(e.path().string(), {}, validationOptions());
    ASSERT_TRUE(plan.isOk()) << plan.status().toString();
    EXPECT_FALSE(plan->nodes.empty()) << e.path();
    EXPECT_FALSE(formatPlan(*plan).empty());
  }
  EXPECT_GE(count, 2);
}

TEST(Examples, TwoStudiosRunSideBySide) {
  auto plan = loadLaunchFile(kExamples + "/two_studios.yaml", {}, validationOptions());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  std::vector<std::string> cameras;
  for (const auto& n : plan->nodes)
    if (n.baseName == "camera") cameras.push_back(n.name);
  EXPECT_EQ(cameras, (std::vector<std::string>{"/studio_a/camera", "/studio_b/camera"}));
  EXPECT_EQ(plan->nodes.size(), 12u);
}

TEST(Examples, LabSplitsOverTwoMachines) {
  auto plan = loadLaunchFile(kExamples + "/lab_two_machines.yaml", {{"subject", "anna"}},
                             validationOptions());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  EXPECT_EQ(plan->master.address, "tcp://10.0.0.10:11411");
  EXPECT_EQ(selectNodes(*plan, "capture").size(), 2u);
  EXPECT_EQ(selectNodes(*plan, "compute").size(), 4u);
  EXPECT_TRUE(masterRunsHere(*plan, "capture"));
  EXPECT_FALSE(masterRunsHere(*plan, "compute"));
  const NodeSpec* exporter = selectNodes(*plan, "compute").back();
  EXPECT_EQ(exporter->name, "exporter");
  EXPECT_TRUE(exporter->required);
  EXPECT_NE(std::find(exporter->argv.begin(), exporter->argv.end(), "out_dir=/data/capture/anna"),
            exporter->argv.end());
}

}  // namespace
}  // namespace modelcap
