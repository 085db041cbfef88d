// The sample bags in bags/ (make sample-bags): readable MCAP, every frame set complete with
// identical stamps across the views, latched calibrations, ground truth beside the images.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "groundtruth.pb.h"
#include "image.pb.h"
#include "modelcap/bag/reader.hpp"

namespace {

struct BagSummary {
  std::map<uint64_t, std::map<std::string, int64_t>> stamps;  // seq -> view -> stamp
  std::set<std::string> calibrations, encodings;
  int poses = 0, views = 0;
};

BagSummary readBag(const std::string& name) {
  BagSummary s;
  const std::string path = std::string(MODELCAP_SOURCE_DIR) + "/bags/" + name;
  auto reader = modelcap::bag::McapReader::open(path);
  EXPECT_TRUE(reader.isOk()) << path << ": " << reader.status().message();
  if (!reader.isOk()) return s;
  auto cursor = (*reader)->messages();
  EXPECT_TRUE(cursor.isOk());
  modelcap::bag::MessageView m;
  while (true) {
    auto more = (*cursor)->next(m);
    EXPECT_TRUE(more.isOk());
    if (!more.isOk() || !*more) break;
    const std::string& topic = m.channel->topic;
    if (topic.rfind("/camera/", 0) == 0 && topic.size() > 6 &&
        topic.substr(topic.size() - 6) == "/image") {
      modelcap::msgs::Image img;
      EXPECT_TRUE(img.ParseFromString(m.message.data));
      EXPECT_EQ(m.message.logTime, static_cast<uint64_t>(img.header().stamp_ns()));
      s.stamps[img.header().seq()][img.header().frame_id()] = img.header().stamp_ns();
      s.encodings.insert(img.encoding());
    } else if (topic.size() > 12 && topic.substr(topic.size() - 12) == "/calibration") {
      s.calibrations.insert(topic);
    } else if (topic == "/groundtruth/pose") {
      modelcap::msgs::GroundTruthPose p;
      EXPECT_TRUE(p.ParseFromString(m.message.data));
      EXPECT_EQ(p.joints_size(), 17);
      ++s.poses;
    } else if (topic == "/groundtruth/front/landmarks") {
      ++s.views;
    }
  }
  return s;
}

void expectSynchronised(const BagSummary& s) {
  for (const auto& [seq, views] : s.stamps) {
    EXPECT_EQ(views.size(), 4u) << "frame set " << seq;
    for (const auto& [view, stamp] : views)
      EXPECT_EQ(stamp, views.begin()->second) << view << " frame " << seq;
  }
}

TEST(SampleBags, StillCaptureHasFourPngViews) {
  BagSummary s = readBag("studio_still.mcap");
  EXPECT_EQ(s.stamps.size(), 1u);
  EXPECT_EQ(s.calibrations.size(), 4u);
  EXPECT_EQ(s.encodings, std::set<std::string>{"png"});
  EXPECT_EQ(s.poses, 1);
  expectSynchronised(s);
}

TEST(SampleBags, ArmRaiseHasHundredSynchronisedFrameSets) {
  BagSummary s = readBag("studio_arm_raise.mcap");
  EXPECT_EQ(s.stamps.size(), 100u);
  EXPECT_EQ(s.calibrations.size(), 4u);
  EXPECT_EQ(s.encodings, std::set<std::string>{"jpeg"});
  EXPECT_EQ(s.poses, 100);
  EXPECT_EQ(s.views, 100);
  expectSynchronised(s);
  ASSERT_TRUE(s.stamps.count(99));
  EXPECT_EQ(s.stamps.at(99).at("front"), 99 * 40000000LL);  // 25 fps
}

}  // namespace
