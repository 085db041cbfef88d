// modelcap-segmenter's wiring over real sockets: a master, the segmenter node and a fake
// camera in one process (each node on its own thread). Images in, one silhouette per image
// out, in order, whatever the image holds.
#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <thread>

#include "modelcap/graph/master.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"
#include "segment_test_util.hpp"

namespace modelcap {
namespace {

NodeOptions opts(const std::string& name, const std::string& master) {
  NodeOptions o;
  o.name = name;
  o.masterAddress = master;
  o.handleSignals = false;
  o.quiet = true;
  return o;
}

msgs::Image rawImage(const cv::Mat& bgr, uint64_t seq) {
  msgs::Image m;
  m.mutable_header()->set_frame_id("front");
  m.mutable_header()->set_seq(seq);
  m.set_width(static_cast<uint32_t>(bgr.cols));
  m.set_height(static_cast<uint32_t>(bgr.rows));
  m.set_encoding("bgr8");
  m.set_step(static_cast<uint32_t>(bgr.cols * 3));
  m.set_data(bgr.data, bgr.total() * 3);
  return m;
}

TEST(SegmenterGraph, OneSilhouettePerImageInOrder) {
  std::atomic<bool> stopMaster{false};
  std::promise<std::string> bound;
  std::thread master([&] {
    MasterOptions o;
    o.address = "tcp://127.0.0.1:*";
    Status s = runMaster(o, stopMaster, [&](const std::string& ep) { bound.set_value(ep); });
    if (!s.isOk()) bound.set_value("");
  });
  const std::string address = bound.get_future().get();
  ASSERT_FALSE(address.empty());

  std::promise<Node*> started;
  std::atomic<int> rc{-1};
  std::thread segmenter([&] {
    Node node(opts("segmenter", address));
    started.set_value(&node);
    SegmenterNodeOptions o;
    o.views = {"front"};
    o.publishDespilled = true;
    rc = runSegmenterNode(node, o);
  });
  Node* segNode = started.get_future().get();

  std::vector<msgs::Silhouette> got;
  int despilled = 0;
  {
    Node cam(opts("camera", address));
    auto pub = cam.advertise<msgs::Image>("camera/front/image");
    ASSERT_TRUE(pub.isOk());
    auto sub = cam.subscribe<msgs::Silhouette>(
        "silhouette/front",
        [&](const msgs::Silhouette& s, const MessageInfo&) { got.push_back(s); });
    auto dsub =
        cam.subscribe<msgs::Image>("camera/front/image_despilled",
                                   [&](const msgs::Image&, const MessageInfo&) { ++despilled; });
    ASSERT_TRUE(sub.isOk() && dsub.isOk());
    ASSERT_TRUE(cam.spinUntil(
        [&] {
          return pub->connectedSubscribers() >= 1 && sub->connectedPublishers() >= 1 &&
                 dsub->connectedPublishers() >= 1;
        },
        20000));
    RenderOptions ro;
    ro.realism = RealismOptions::studio(1);
    auto r = renderView(segtest::blockPerson(), segtest::frontCamera(), ro);
    ASSERT_TRUE(r.isOk());
    msgs::Image good = rawImage(r->colour, 1);
    msgs::Image bad = good;
    bad.set_encoding("yuv422");
    bad.mutable_header()->set_seq(2);
    msgs::Image empty = good;
    empty.set_width(0);
    empty.mutable_header()->set_seq(3);
    msgs::Image good2 = good;
    good2.mutable_header()->set_seq(4);
    for (const auto* m : {&good, &bad, &empty, &good2}) ASSERT_TRUE(pub->publish(*m).isOk());
    ASSERT_TRUE(cam.spinUntil([&] { return got.size() >= 4 && despilled >= 2; }, 20000))
        << got.size() << " silhouettes";
  }
  segNode->shutdown();
  segmenter.join();
  stopMaster = true;
  master.join();
  EXPECT_EQ(rc.load(), 0);
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(got[0].status(), msgs::Silhouette::STATUS_OK) << got[0].reason();
  EXPECT_EQ(got[1].status(), msgs::Silhouette::STATUS_BAD_INPUT);
  EXPECT_EQ(got[2].status(), msgs::Silhouette::STATUS_BAD_INPUT);
  EXPECT_EQ(got[3].status(), msgs::Silhouette::STATUS_OK);
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i].header().seq(), i + 1);
  EXPECT_FALSE(got[0].mask_png().empty());
  EXPECT_FALSE(got[0].chain_code().empty());
}

}  // namespace
}  // namespace modelcap
