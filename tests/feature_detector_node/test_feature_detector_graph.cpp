// modelcap-feature-detector's wiring over real sockets: a master, the feature-detector node and
// a fake segmenter (calibrations latched, camera images, silhouettes) in one process, each node
// on its own thread. Three frame sets in, one BodyFeatures per silhouette out, in order, also for a set
// with a broken silhouette.
#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <map>
#include <thread>

#include "feature_test_util.hpp"
#include "modelcap/feature_detector/feature_detector_node.hpp"
#include "modelcap/graph/master.hpp"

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

TEST(FeatureDetectorGraph, OneFeaturesMessagePerSilhouetteInOrder) {
  const auto& set = fdtest::studioSet();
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
  std::thread detector([&] {
    Node node(opts("feature_detector", address));
    started.set_value(&node);
    rc = runFeatureDetectorNode(node, FeatureDetectorNodeOptions{});
  });
  Node* detNode = started.get_future().get();

  std::map<std::string, std::vector<msgs::BodyFeatures>> got;
  size_t total = 0;
  {
    Node seg(opts("segmenter", address));
    std::vector<Publisher<msgs::Silhouette>> sils;
    std::vector<Publisher<msgs::Image>> imgs;  // the camera's, here from the same node
    std::vector<Publisher<msgs::CameraCalibration>> cals;
    std::vector<Subscription> subs;
    for (const auto& v : set.views) {
      auto s = seg.advertise<msgs::Silhouette>("silhouette/" + v);
      auto im = seg.advertise<msgs::Image>("camera/" + v + "/image");
      ASSERT_TRUE(im.isOk());
      imgs.push_back(std::move(*im));
      auto c =
          seg.advertise<msgs::CameraCalibration>("camera/" + v + "/calibration", QoS::latched(1));
      ASSERT_TRUE(s.isOk() && c.isOk());
      sils.push_back(std::move(*s));
      cals.push_back(std::move(*c));
      auto sub = seg.subscribe<msgs::BodyFeatures>(
          "features/" + v, [&, v](const msgs::BodyFeatures& m, const MessageInfo&) {
            got[v].push_back(m);
            ++total;
          });
      ASSERT_TRUE(sub.isOk());
      subs.push_back(std::move(*sub));
    }
    ASSERT_TRUE(seg.spinUntil(
        [&] {
          for (size_t i = 0; i < set.views.size(); ++i) {
            if (sils[i].connectedSubscribers() < 1 || cals[i].connectedSubscribers() < 1 ||
                // Only the side views' images are subscribed (front and back ones unused).
                ((set.views[i] == "left" || set.views[i] == "right") &&
                 imgs[i].connectedSubscribers() < 1) ||
                subs[i].connectedPublishers() < 1) {
              return false;
            }
          }
          return true;
        },
        20000));
    for (size_t i = 0; i < set.views.size(); ++i) {
      if (set.views[i] == "front" || set.views[i] == "back") {
        EXPECT_EQ(imgs[i].connectedSubscribers(), 0u) << set.views[i] << " images are not used";
      }
      ASSERT_TRUE(cals[i].publish(set.calibrations[i]).isOk());
    }
    for (uint64_t seq = 1; seq <= 3; ++seq) {
      for (size_t i = 0; i < set.views.size(); ++i) {
        ASSERT_TRUE(imgs[i].publish(fdtest::imageOf(i, seq)).isOk());
        msgs::Silhouette s = fdtest::silhouetteOf(i, seq);
        if (seq == 2 && i == 0) s.set_mask_png("broken");
        ASSERT_TRUE(sils[i].publish(s).isOk());
      }
    }
    ASSERT_TRUE(seg.spinUntil([&] { return total >= 12; }, 30000)) << total << " features";
  }
  detNode->shutdown();
  detector.join();
  stopMaster = true;
  master.join();
  EXPECT_EQ(rc.load(), 0);
  for (const auto& v : set.views) {
    SCOPED_TRACE(v);
    ASSERT_EQ(got[v].size(), 3u);
    for (size_t k = 0; k < 3; ++k) {
      const msgs::BodyFeatures& m = got[v][k];
      EXPECT_EQ(m.header().seq(), k + 1);
      EXPECT_EQ(m.header().frame_id(), v);
      const bool broken = v == "front" && k == 1;
      if (broken) {
        EXPECT_EQ(m.status(), msgs::BodyFeatures::STATUS_BAD_INPUT);
        EXPECT_NE(m.reason().find("mask_png"), std::string::npos) << m.reason();
      } else {
        EXPECT_TRUE(m.status() == msgs::BodyFeatures::STATUS_OK ||
                    m.status() == msgs::BodyFeatures::STATUS_PARTIAL)
            << m.reason();
        EXPECT_FALSE(m.labels_png().empty());
        EXPECT_GT(m.features_size(), 0);
      }
    }
  }
}

}  // namespace
}  // namespace modelcap
