// diffBags: what it reports, and what it does not care about (the order across topics).
#include <gtest/gtest.h>

#include <filesystem>

#include "features.pb.h"
#include "header.pb.h"
#include "modelcap/bag/writer.hpp"
#include "modelcap/graph/type_support.hpp"
#include "modelcap/replay/replay.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;

struct Msg {
  std::string topic;
  uint64_t timeNs;
  const google::protobuf::Message* message;
};

std::string writeBag(const std::string& name, const std::vector<Msg>& msgs) {
  const fs::path dir = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "replay_diff";
  fs::create_directories(dir);
  const std::string path = (dir / name).string();
  auto w = bag::McapWriter::open(path, bag::WriterOptions{});
  MC_CHECK(w.isOk(), w.status().toString());
  std::map<std::string, uint16_t> channels;
  for (const Msg& m : msgs) {
    if (!channels.count(m.topic)) {
      const TypeInfo& t = typeInfo(m.message->GetDescriptor());
      auto c = (*w)->addProtobufTopic(m.topic, t.name, t.descriptorSet);
      MC_CHECK(c.isOk(), c.status().toString());
      channels[m.topic] = *c;
    }
    MC_CHECK((*w)->write(channels[m.topic], 0, m.timeNs, m.timeNs, m.message->SerializeAsString())
                 .isOk(),
             "write");
  }
  MC_CHECK((*w)->close().isOk(), "close");
  return path;
}

msgs::BodyFeatures features(double x1) {
  msgs::BodyFeatures f;
  f.mutable_header()->set_frame_id("front");
  auto* a = f.add_features();
  a->set_name("head_top");
  a->set_x(320);
  auto* b = f.add_features();
  b->set_name("l_hand_tip");
  b->set_x(x1);
  return f;
}

TEST(DiffBags, NamesAFieldInsideARepeatedMessage) {
  const auto f1 = features(447.0), f2 = features(448.5);
  const auto a = writeBag("rep_a.mcap", {{"/features/front", 10, &f1}});
  const auto b = writeBag("rep_b.mcap", {{"/features/front", 10, &f2}});
  auto d = replay::diffBags(a, b);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  ASSERT_TRUE(d->has_value());
  EXPECT_NE((*d)->find("features[1].x"), std::string::npos) << **d;
  EXPECT_NE((*d)->find("447"), std::string::npos) << **d;
  EXPECT_NE((*d)->find("448.5"), std::string::npos) << **d;
}

TEST(DiffBags, TheOrderAcrossTopicsOfOneStepDoesNotMatter) {
  msgs::Header h1, h2;
  h1.set_frame_id("left");
  h2.set_frame_id("right");
  const auto a = writeBag("ord_a.mcap", {{"/a", 5, &h1}, {"/b", 5, &h2}, {"/a", 6, &h1}});
  const auto b = writeBag("ord_b.mcap", {{"/b", 5, &h2}, {"/a", 5, &h1}, {"/a", 6, &h1}});
  auto d = replay::diffBags(a, b);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  EXPECT_FALSE(d->has_value()) << **d;
  // Within a topic the order does matter.
  msgs::Header h3;
  h3.set_frame_id("other");
  const auto c = writeBag("ord_c.mcap", {{"/a", 5, &h3}, {"/b", 5, &h2}, {"/a", 6, &h1}});
  auto e = replay::diffBags(a, c);
  ASSERT_TRUE(e.isOk());
  ASSERT_TRUE(e->has_value());
  EXPECT_NE((*e)->find("/a #0"), std::string::npos) << **e;
}

TEST(DiffBags, SaysWhichTopicHasMoreMessages) {
  msgs::Header h;
  const auto a = writeBag("cnt_a.mcap", {{"/a", 5, &h}, {"/b", 5, &h}});
  const auto b = writeBag("cnt_b.mcap", {{"/a", 5, &h}, {"/b", 5, &h}, {"/b", 6, &h}});
  auto d = replay::diffBags(a, b);
  ASSERT_TRUE(d.isOk());
  ASSERT_TRUE(d->has_value());
  EXPECT_NE((*d)->find("topic /b: expected 1 messages, got 2"), std::string::npos) << **d;
}

}  // namespace
}  // namespace modelcap
