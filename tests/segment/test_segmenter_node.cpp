// The segmenter node's logic (no sockets): decoding, messages, bad inputs.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "modelcap/segment/chain.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"
#include "segment_test_util.hpp"

namespace modelcap {
namespace {

using namespace segtest;

RenderOutput scene(const RealismOptions& r = RealismOptions::studio(3)) {
  RenderOptions ro;
  ro.realism = r;
  auto out = renderView(blockPerson(), frontCamera(), ro);
  MC_CHECK(out.isOk(), "render");
  return std::move(*out);
}

msgs::Image rawImage(const cv::Mat& bgr, const std::string& view, uint64_t seq) {
  msgs::Image m;
  m.mutable_header()->set_frame_id(view);
  m.mutable_header()->set_stamp_ns(1'000'000'000LL + static_cast<int64_t>(seq));
  m.mutable_header()->set_seq(seq);
  m.set_width(static_cast<uint32_t>(bgr.cols));
  m.set_height(static_cast<uint32_t>(bgr.rows));
  m.set_encoding("bgr8");
  m.set_step(static_cast<uint32_t>(bgr.cols * 3));
  const cv::Mat c = bgr.isContinuous() ? bgr : bgr.clone();
  m.set_data(c.data, c.total() * 3);
  return m;
}

msgs::Image encoded(const cv::Mat& bgr, const std::string& enc) {
  msgs::Image m = rawImage(bgr, "front", 1);
  std::vector<uint8_t> bytes;
  EXPECT_TRUE(cv::imencode(enc == "png" ? ".png" : ".jpg", bgr, bytes));
  m.set_encoding(enc);
  m.set_step(0);
  m.set_data(bytes.data(), bytes.size());
  return m;
}

SegmenterLogic makeLogic(SegmenterNodeOptions o = {}) {
  auto l = SegmenterLogic::create(o);
  MC_CHECK(l.isOk(), l.status().message().c_str());
  return std::move(*l);
}

TEST(SegmenterNode, RawImageGivesSilhouette) {
  const RenderOutput r = scene();
  SegmenterNodeOptions o;
  o.publishPoints = true;
  SegmenterLogic logic = makeLogic(o);
  const auto out = logic.process("front", rawImage(r.colour, "front", 42));
  const msgs::Silhouette& s = out.silhouette;
  EXPECT_EQ(s.status(), msgs::Silhouette::STATUS_OK) << s.reason();
  EXPECT_EQ(s.reason(), "ok");
  EXPECT_EQ(s.header().frame_id(), "front");
  EXPECT_EQ(s.header().seq(), 42u);
  EXPECT_EQ(s.header().stamp_ns(), 1'000'000'042LL);
  EXPECT_EQ(s.width(), 640u);
  EXPECT_EQ(s.height(), 480u);
  EXPECT_EQ(s.key_mode(), "auto");
  EXPECT_NEAR(s.key_b(), 190, 3);
  auto mask = decodeSilhouetteMask(s);
  ASSERT_TRUE(mask.isOk()) << mask.status().toString();
  EXPECT_GE(maskIou(*mask, r.mask), 0.98);
  EXPECT_EQ(static_cast<int>(s.area()), cv::countNonZero(*mask));
  EXPECT_EQ(cv::Rect(s.bbox_x(), s.bbox_y(), s.bbox_width(), s.bbox_height()),
            cv::boundingRect(*mask));
  auto chain = decodeSilhouetteChain(s);
  ASSERT_TRUE(chain.isOk());
  ASSERT_EQ(static_cast<int>(chain->size()) * 2, s.chain_points_size());
  for (size_t i = 0; i < chain->size(); ++i) {
    EXPECT_EQ((*chain)[i].x, s.chain_points(static_cast<int>(2 * i)));
    EXPECT_EQ((*chain)[i].y, s.chain_points(static_cast<int>(2 * i + 1)));
    EXPECT_EQ(mask->at<uint8_t>((*chain)[i]), 255);
  }
  EXPECT_TRUE(isClosed8Connected(*chain));
  EXPECT_FALSE(out.despilled.has_value());
}

TEST(SegmenterNode, EncodingsAndStep) {
  const RenderOutput r = scene();
  SegmenterLogic logic = makeLogic();
  for (const std::string enc : {"png", "jpeg"}) {
    const auto out = logic.process("front", encoded(r.colour, enc));
    ASSERT_EQ(out.silhouette.status(), msgs::Silhouette::STATUS_OK) << enc;
    auto mask = decodeSilhouetteMask(out.silhouette);
    ASSERT_TRUE(mask.isOk());
    EXPECT_GE(maskIou(*mask, r.mask), enc == "png" ? 0.98 : 0.96) << enc;
  }
  cv::Mat rgb;
  cv::cvtColor(r.colour, rgb, cv::COLOR_BGR2RGB);
  msgs::Image m = rawImage(rgb, "front", 1);
  m.set_encoding("rgb8");
  EXPECT_EQ(logic.process("front", m).silhouette.status(), msgs::Silhouette::STATUS_OK);
  // Padded rows (step > width * 3).
  cv::Mat wide(r.colour.rows, r.colour.cols + 7, CV_8UC3, cv::Scalar(0, 0, 0));
  r.colour.copyTo(wide(cv::Rect(0, 0, r.colour.cols, r.colour.rows)));
  msgs::Image p = rawImage(wide, "front", 2);
  p.set_width(static_cast<uint32_t>(r.colour.cols));
  const auto out = logic.process("front", p);
  ASSERT_EQ(out.silhouette.status(), msgs::Silhouette::STATUS_OK) << out.silhouette.reason();
  EXPECT_GE(maskIou(*decodeSilhouetteMask(out.silhouette), r.mask), 0.98);
}

TEST(SegmenterNode, EveryBadInputGivesAStatusAndTheNextFrameWorks) {
  const RenderOutput r = scene();
  SegmenterLogic logic = makeLogic();
  const msgs::Image good = rawImage(r.colour, "front", 1);
  std::vector<std::pair<std::string, msgs::Image>> bad;
  auto add = [&](const std::string& what, auto&& edit) {
    msgs::Image m = good;
    edit(m);
    bad.emplace_back(what, m);
  };
  add("unknown encoding", [](msgs::Image& m) { m.set_encoding("yuv422"); });
  add("mono8", [](msgs::Image& m) { m.set_encoding("mono8"); });
  add("empty encoding", [](msgs::Image& m) { m.set_encoding(""); });
  add("zero width", [](msgs::Image& m) { m.set_width(0); });
  add("zero height", [](msgs::Image& m) { m.set_height(0); });
  add("zero size no data", [](msgs::Image& m) {
    m.set_width(0);
    m.set_height(0);
    m.clear_data();
  });
  add("short data", [](msgs::Image& m) { m.mutable_data()->resize(1000); });
  add("step too small", [](msgs::Image& m) { m.set_step(100); });
  add("absurd size", [](msgs::Image& m) {
    m.set_width(4'000'000'000u);
    m.set_height(4'000'000'000u);
  });
  add("garbage png", [](msgs::Image& m) {
    m.set_encoding("png");
    m.set_data("\x89PNG not really");
  });
  add("empty jpeg", [](msgs::Image& m) {
    m.set_encoding("jpeg");
    m.clear_data();
  });
  for (const auto& [what, m] : bad) {
    const auto out = logic.process("front", m);
    EXPECT_EQ(out.silhouette.status(), msgs::Silhouette::STATUS_BAD_INPUT) << what;
    EXPECT_TRUE(out.silhouette.flags() & msgs::Silhouette::FLAG_EMPTY) << what;
    EXPECT_NE(out.silhouette.reason().find("bad input"), std::string::npos) << what;
    EXPECT_TRUE(out.silhouette.mask_png().empty());
    EXPECT_EQ(out.silhouette.header().seq(), 1u);
    // The next good frame is processed.
    EXPECT_EQ(logic.process("front", good).silhouette.status(), msgs::Silhouette::STATUS_OK)
        << "after " << what;
  }
  EXPECT_EQ(logic.process("nowhere", good).silhouette.status(), msgs::Silhouette::STATUS_BAD_INPUT);
  // A valid image with nobody in it, and one without a blue screen.
  const cv::Mat blue(480, 640, CV_8UC3, cv::Scalar(190, 80, 30));
  const auto none = logic.process("left", rawImage(blue, "left", 3));
  EXPECT_EQ(none.silhouette.status(), msgs::Silhouette::STATUS_NO_PERSON);
  EXPECT_NE(none.silhouette.reason().find("no person"), std::string::npos);
  EXPECT_EQ(none.silhouette.header().frame_id(), "left");
  const cv::Mat grey(480, 640, CV_8UC3, cv::Scalar(120, 120, 120));
  EXPECT_EQ(logic.process("back", rawImage(grey, "back", 4)).silhouette.status(),
            msgs::Silhouette::STATUS_BAD_KEY);
  // An empty frame_id takes the view's name.
  msgs::Image noFrame = good;
  noFrame.mutable_header()->clear_frame_id();
  EXPECT_EQ(logic.process("right", noFrame).silhouette.header().frame_id(), "right");
}

TEST(SegmenterNode, DespilledImage) {
  const RenderOutput r = scene(RealismOptions::harsh(1));
  SegmenterNodeOptions o;
  o.publishDespilled = true;
  SegmenterLogic logic = makeLogic(o);
  const auto out = logic.process("front", rawImage(r.colour, "front", 5));
  ASSERT_TRUE(out.despilled.has_value());
  EXPECT_EQ(out.despilled->encoding(), "bgr8");
  EXPECT_EQ(out.despilled->header().seq(), 5u);
  auto img = decodeImage(*out.despilled);
  ASSERT_TRUE(img.isOk());
  EXPECT_EQ(img->size(), r.colour.size());
  EXPECT_GT(cv::norm(*img, r.colour, cv::NORM_L1), 0.0);
}

TEST(SegmenterNode, Parameters) {
  {
    ParamSet p;
    auto o = declareSegmenterParams(p);
    ASSERT_TRUE(o.isOk());
    EXPECT_EQ(o->views, (std::vector<std::string>{"front", "left", "back", "right"}));
    EXPECT_TRUE(o->validate().isOk());
    EXPECT_TRUE(p.check().isOk());
  }
  {
    ParamSet p;
    ASSERT_TRUE(p.addOverride("views= a, b").isOk());
    ASSERT_TRUE(p.addOverride("key_mode=given").isOk());
    ASSERT_TRUE(p.addOverride("key_bgr=[40,200,60]").isOk());
    ASSERT_TRUE(p.addOverride("despill=true").isOk());
    auto o = declareSegmenterParams(p);
    ASSERT_TRUE(o.isOk()) << o.status().toString();
    EXPECT_TRUE(p.check().isOk()) << p.check().toString();
    EXPECT_EQ(o->views, (std::vector<std::string>{"a", "b"}));
    EXPECT_EQ(o->segmenter.keyMode, KeyMode::kGiven);
    EXPECT_EQ(o->segmenter.keyColour, cv::Vec3b(40, 200, 60));
    EXPECT_TRUE(o->publishDespilled);
  }
  {
    ParamSet p;
    ASSERT_TRUE(p.addOverride("key_mode=bogus").isOk());
    EXPECT_FALSE(declareSegmenterParams(p).isOk());
  }
  {
    ParamSet p;
    ASSERT_TRUE(p.addOverride("key_mode=plate").isOk());
    auto o = declareSegmenterParams(p);
    ASSERT_TRUE(o.isOk());
    EXPECT_FALSE(o->validate().isOk());  // no plate path
    EXPECT_FALSE(SegmenterLogic::create(*o).isOk());
  }
  SegmenterNodeOptions o;
  o.views = {"front", "front"};
  EXPECT_FALSE(o.validate().isOk());
}

TEST(SegmenterNode, PlatePerView) {
  RenderOptions ro;
  ro.background = {190, 150, 200};
  ro.realism = RealismOptions::studio(2);
  const Camera cam = frontCamera();
  auto plate = renderView(makeBox({50, 50, 50}, {51, 51, 51}), cam, ro);
  auto frame = renderView(blockPerson(), cam, ro);
  ASSERT_TRUE(plate.isOk() && frame.isOk());
  const std::string path = outDir() + "/plate_front.png";
  ASSERT_TRUE(cv::imwrite(path, plate->colour));
  SegmenterNodeOptions o;
  o.views = {"front"};
  o.segmenter.method = SegmentMethod::kPlateDifference;
  o.platePath = outDir() + "/plate_{view}.png";
  auto logic = SegmenterLogic::create(o);
  ASSERT_TRUE(logic.isOk()) << logic.status().toString();
  const auto out = logic->process("front", rawImage(frame->colour, "front", 1));
  ASSERT_EQ(out.silhouette.status(), msgs::Silhouette::STATUS_OK) << out.silhouette.reason();
  EXPECT_EQ(out.silhouette.key_mode(), "plate_difference");
  EXPECT_GE(maskIou(*decodeSilhouetteMask(out.silhouette), frame->mask), 0.97);
  o.views = {"front", "left"};  // no plate_left.png
  EXPECT_FALSE(SegmenterLogic::create(o).isOk());
}

}  // namespace
}  // namespace modelcap
