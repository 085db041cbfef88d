// The camera node: in-process (library) from a capture folder and the studio, its errors, and
// one multi-process run (master + modelcap-camera + two `modelcap topic echo`).
#include <gtest/gtest.h>

#include <set>

#include <atomic>
#include <filesystem>
#include <future>
#include <map>
#include <opencv2/videoio.hpp>
#include <regex>
#include <thread>

#include "modelcap/camera/calibration_io.hpp"
#include "modelcap/camera/rigs.hpp"
#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "process.hpp"

namespace fs = std::filesystem;
using namespace modelcap;

namespace {

NodeOptions opts(const std::string& name, const std::string& master) {
  NodeOptions o;
  o.name = name;
  o.masterAddress = master;
  o.handleSignals = false;
  o.quiet = true;
  return o;
}

fs::path tempDir(const std::string& name) {
  fs::path p =
      fs::temp_directory_path() / ("modelcap-test-camnode-" + std::to_string(getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// A 4-view capture folder of `frames` frames, 40x30, distinct pixels per view and frame.
fs::path makeFolder(const std::string& name, int frames) {
  fs::path dir = tempDir(name);
  RigOptions ro;
  ro.width = 40;
  ro.height = 30;
  auto w = CaptureWriter::create(dir.string(), orthogonal4(ro));
  EXPECT_TRUE(w.isOk());
  for (int v = 0; v < 4; ++v)
    for (int f = 0; f < frames; ++f)
      EXPECT_TRUE(w->write(v, f, cv::Mat(30, 40, CV_8UC3, cv::Scalar(v * 50, f * 20, 7))).isOk());
  return dir;
}

struct Received {
  std::mutex mu;
  std::map<std::string, std::vector<std::pair<uint64_t, int64_t>>> stamps;  // view -> (seq, stamp)
  std::map<std::string, msgs::CameraCalibration> calibrations;
  std::map<std::string, cv::Mat> lastImage;
  int poses = 0, gtViews = 0;
};

// Runs a CameraPublisher on its own thread while `views` are received here.
void runAndReceive(const std::string& master, const CameraNodeConfig& config,
                   const std::vector<std::string>& views, size_t perView, Received* rx,
                   bool groundtruth = false) {
  Node sub(opts("rx", master));
  std::vector<Subscription> subs;
  for (const auto& v : views) {
    auto s = sub.subscribe<msgs::Image>(
        str("camera/", v, "/image"), [rx, v](const msgs::Image& m, const MessageInfo&) {
          std::lock_guard<std::mutex> l(rx->mu);
          rx->stamps[v].emplace_back(m.header().seq(), m.header().stamp_ns());
          auto img = fromImageMsg(m);
          if (img) rx->lastImage[v] = *img;
        });
    ASSERT_TRUE(s.isOk());
    subs.push_back(*s);
    auto c = sub.subscribe<msgs::CameraCalibration>(
        str("camera/", v, "/calibration"),
        [rx, v](const msgs::CameraCalibration& m, const MessageInfo&) { rx->calibrations[v] = m; },
        QoS::latched(1));
    ASSERT_TRUE(c.isOk());
    subs.push_back(*c);
  }
  if (groundtruth) {
    auto p = sub.subscribe<msgs::GroundTruthPose>(
        "groundtruth/pose",
        [rx](const msgs::GroundTruthPose&, const MessageInfo&) { rx->poses++; });
    ASSERT_TRUE(p.isOk());
    subs.push_back(*p);
    auto g = sub.subscribe<msgs::GroundTruthView>(
        str("groundtruth/", views[0], "/landmarks"),
        [rx](const msgs::GroundTruthView& m, const MessageInfo&) {
          rx->gtViews++;
          EXPECT_GT(m.landmarks_size(), 5);
        });
    ASSERT_TRUE(g.isOk());
    subs.push_back(*g);
  }
  std::promise<Status> result;
  std::thread pubThread([&] {
    Node node(opts("camera", master));
    auto pub = CameraPublisher::create(node, config);
    if (!pub) {
      result.set_value(pub.status());
      return;
    }
    result.set_value((*pub)->run());
    node.spinUntil([] { return false; }, 300);  // let the last messages leave
  });
  auto done = [&] {
    std::lock_guard<std::mutex> l(rx->mu);
    for (const auto& v : views)
      if (rx->stamps[v].size() < perView || !rx->calibrations.count(v)) return false;
    return true;
  };
  EXPECT_TRUE(sub.spinUntil(done, 30000));
  pubThread.join();
  Status s = result.get_future().get();
  EXPECT_TRUE(s.isOk()) << s.message();
}

TEST(CameraNode, StudioSourcePublishesTheViewsAskedFor) {
  CameraNodeConfig c;
  c.source = "studio";
  c.subjectModel = "ellipsoids";
  c.size = "160x120";
  c.views = "back,front";  // the rig's order is kept: front, back
  auto src = openFrameSource(c);
  ASSERT_TRUE(src.isOk()) << src.status().message();
  ASSERT_EQ((*src)->cameras().size(), 2u);
  EXPECT_EQ((*src)->cameras()[0].name, "front");
  EXPECT_EQ((*src)->cameras()[1].name, "back");
  FrameSet set;
  auto got = readFrameSet(**src, c, 0, 0, &set);
  ASSERT_TRUE(got.isOk() && *got) << got.status().message();
  std::vector<TopicMessage> msgs;
  ASSERT_TRUE(frameMessages(**src, c, set, &msgs).isOk());
  std::set<std::string> topics;
  for (const auto& m : msgs) topics.insert(m.topic);
  EXPECT_TRUE(topics.count("camera/front/image") && topics.count("camera/back/image"));
  EXPECT_TRUE(topics.count("groundtruth/back/mask"));
  EXPECT_FALSE(topics.count("camera/left/image") || topics.count("groundtruth/left/mask"));
  c.views = "front,top";
  auto bad = openFrameSource(c);
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.status().message().find("no view 'top'"), std::string::npos)
      << bad.status().message();
}

}  // namespace

TEST(CameraNode, PublishesAFolderWithIdenticalStampsAcrossViews) {
  MasterThread master;
  ASSERT_FALSE(master.address().empty());
  fs::path dir = makeFolder("inproc", 5);
  CameraNodeConfig c;
  c.source = "folder";
  c.path = dir.string();
  c.rateHz = 0;
  c.fps = 10;
  c.waitForSubscribers = 4;
  Received rx;
  const std::vector<std::string> views{"front", "left", "back", "right"};
  runAndReceive(master.address(), c, views, 5, &rx);
  for (const auto& v : views) {
    ASSERT_EQ(rx.stamps[v].size(), 5u) << v;
    for (size_t i = 0; i < 5; ++i) {
      EXPECT_EQ(rx.stamps[v][i].first, i);
      EXPECT_EQ(rx.stamps[v][i].second, static_cast<int64_t>(i) * 100000000) << v;  // i / 10 fps
      EXPECT_EQ(rx.stamps[v][i], rx.stamps["front"][i]);
    }
    auto cam = fromCalibrationMsg(rx.calibrations[v]);
    ASSERT_TRUE(cam.isOk()) << cam.status().message();
    EXPECT_EQ(cam->width, 40);
  }
  // Raw bgr8 images carry the folder's pixels.
  EXPECT_EQ(rx.lastImage["left"].at<cv::Vec3b>(3, 3), cv::Vec3b(50, 80, 7));
}

TEST(CameraNode, LoopKeepsCountingAndPngPassesThrough) {
  MasterThread master;
  fs::path dir = makeFolder("loop", 2);
  CameraNodeConfig c;
  c.source = "folder";
  c.path = dir.string();
  c.views = "back,front";
  c.encoding = "png";
  c.rateHz = 0;
  c.loop = true;
  c.waitForSubscribers = 1;
  // The looping publisher runs until its node stops: receive 5 and stop it from here.
  Node sub(opts("rx", master.address()));
  std::vector<std::pair<uint64_t, int64_t>> got;
  auto s = sub.subscribe<msgs::Image>("camera/back/image",
                                      [&](const msgs::Image& m, const MessageInfo&) {
                                        got.emplace_back(m.header().seq(), m.header().stamp_ns());
                                        EXPECT_EQ(m.encoding(), "png");
                                      });
  ASSERT_TRUE(s.isOk());
  std::atomic<bool> stop{false};
  std::thread t([&] {
    Node node(opts("camera", master.address()));
    auto pub = CameraPublisher::create(node, c);
    ASSERT_TRUE(pub.isOk());
    EXPECT_EQ((*pub)->cameras()[0].name, "back");
    while (!stop) {
      auto r = (*pub)->publishNext();
      ASSERT_TRUE(r.isOk() && *r);
      node.spinOnce(1);
    }
  });
  EXPECT_TRUE(sub.spinUntil([&] { return got.size() >= 5; }, 20000));
  stop = true;
  t.join();
  ASSERT_GE(got.size(), 5u);
  for (size_t i = 0; i < 5; ++i)
    EXPECT_EQ(got[i].second, static_cast<int64_t>(i) * 40000000);  // 25 fps
}

TEST(CameraNode, StudioPublishesImagesAndGroundTruth) {
  MasterThread master;
  CameraNodeConfig c;
  c.source = "studio";
  c.size = "64x48";
  c.motion = "arm-raise";
  c.frames = 3;
  c.rateHz = 0;
  c.encoding = "jpeg";
  c.waitForSubscribers = 2;
  Received rx;
  runAndReceive(master.address(), c, {"front", "right"}, 3, &rx, true);
  EXPECT_EQ(rx.stamps["right"], rx.stamps["front"]);
  EXPECT_EQ(rx.lastImage["front"].cols, 64);
}

TEST(CameraNode, ErrorsNameTheFileOrDevice) {
  fs::path dir = makeFolder("errors", 2);
  CameraNodeConfig c;
  c.source = "folder";
  c.path = dir.string();
  fs::remove(dir / "left" / "000001.png");
  auto r = openFrameSource(c);
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("mismatched frame counts"), std::string::npos)
      << r.status().message();
  fs::remove(dir / "calibration.yaml");
  r = openFrameSource(c);
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("calibration.yaml"), std::string::npos);
  c.source = "device";
  c.path = makeFolder("dev", 1).string() + "/calibration.yaml";
  c.views = "front=/dev/modelcap-no-such-camera";
  r = openFrameSource(c);
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("/dev/modelcap-no-such-camera"), std::string::npos)
      << r.status().message();
  c.source = "video";
  c.path = dir.string();
  EXPECT_FALSE(openFrameSource(c).isOk());
  c.source = "tape";
  EXPECT_FALSE(openFrameSource(c).isOk());
}

TEST(CameraNode, VideoSourceReadsOneFilePerView) {
  fs::path dir = tempDir("video");
  RigOptions ro;
  ro.width = 64;
  ro.height = 48;
  auto cams = orthogonal4(ro);
  ASSERT_TRUE(writeCalibration((dir / "calibration.yaml").string(), cams).isOk());
  for (const auto& cam : cams) {
    cv::VideoWriter w((dir / (cam.name + ".avi")).string(),
                      cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(64, 48));
    if (!w.isOpened()) GTEST_SKIP() << "no MJPG AVI writer in this OpenCV";
    for (int f = 0; f < 3; ++f) w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(f * 60, 100, 30)));
  }
  CameraNodeConfig c;
  c.source = "video";
  c.path = dir.string();
  c.views = "front,back";
  auto src = openFrameSource(c);
  if (!src.isOk() && src.status().message().find("cannot open") != std::string::npos)
    GTEST_SKIP() << "no AVI reader: " << src.status().message();
  ASSERT_TRUE(src.isOk()) << src.status().message();
  EXPECT_EQ((*src)->frames(), 3);
  EXPECT_DOUBLE_EQ((*src)->fps(), 10.0);
  FrameSet set;
  for (int f = 0; f < 3; ++f) {
    auto more = readFrameSet(**src, c, f, 0, &set);
    ASSERT_TRUE(more.isOk() && *more) << (more.isOk() ? "" : more.status().message());
    EXPECT_EQ(set.stampNs, f * 100000000LL);
    ASSERT_EQ(set.images.size(), 2u);
    EXPECT_EQ(set.images[1].cols, 64);
  }
  auto end = readFrameSet(**src, c, 3, 0, &set);
  ASSERT_TRUE(end.isOk());
  EXPECT_FALSE(*end);
  // A view without a video is an error naming it.
  fs::remove(dir / "back.avi");
  auto bad = openFrameSource(c);
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.status().message().find((dir / "back").string()), std::string::npos)
      << bad.status().message();
}

TEST(CameraNode, ImageMessagesRoundTrip) {
  cv::Mat img(5, 7, CV_8UC3, cv::Scalar(1, 2, 3));
  img.at<cv::Vec3b>(2, 3) = cv::Vec3b(9, 8, 7);
  for (const char* enc : {"raw", "png"}) {
    msgs::Image m;
    ASSERT_TRUE(toImageMsg(img, enc, 90, &m).isOk());
    auto back = fromImageMsg(m);
    ASSERT_TRUE(back.isOk());
    EXPECT_EQ(cv::norm(*back, img, cv::NORM_INF), 0.0) << enc;
  }
  RigOptions ro;
  auto cams = orthogonal4(ro);
  auto cam = fromCalibrationMsg(toCalibrationMsg(cams[1]));
  ASSERT_TRUE(cam.isOk());
  EXPECT_EQ(cam->K, cams[1].K);
  EXPECT_EQ(cam->R, cams[1].R);
  EXPECT_EQ(cam->t, cams[1].t);
}

// Real processes: modelcap master, modelcap-camera publishing a folder, two `topic echo`s.
TEST(CameraNodeProcess, EchoedStampsAreIdenticalAcrossViews) {
  using modelcap::testing::binPath;
  using modelcap::testing::Process;
  fs::path dir = makeFolder("multiproc", 4);
  Process master({binPath("modelcap"), "master", "--master", "tcp://127.0.0.1:*"});
  auto line = master.waitForPrefix("modelcap master: listening on ", 10000);
  ASSERT_TRUE(line) << master.rest();
  const std::string addr = line->substr(line->rfind(' ') + 1);
  auto echo = [&](const std::string& view) {
    return std::make_unique<Process>(
        std::vector<std::string>{binPath("modelcap"), "--master", addr, "topic", "echo",
                                 "/camera/" + view + "/image", "--count", "4", "--json"});
  };
  auto front = echo("front"), right = echo("right");
  Process camera({binPath("modelcap-camera"), "--master", addr, "--param", "source=folder",
                  "--param", "path=" + dir.string(), "--param", "rate_hz=50", "--param", "fps=5",
                  "--param", "wait_for_subscribers=2", "--param", "encoding=png"});
  auto stamps = [](Process& p) {
    std::vector<std::string> out;
    std::regex re("\"stamp_?[nN]s\":\\s*\"?([0-9]+)");
    while (out.size() < 4) {
      auto l = p.readLine(30000);
      if (!l) break;
      std::smatch m;
      if (std::regex_search(*l, m, re))
        out.push_back(m[1]);
      else if (l->find("\"header\"") != std::string::npos)
        out.push_back("0");  // proto3 omits 0
    }
    return out;
  };
  auto fs_ = stamps(*front), rs = stamps(*right);
  EXPECT_EQ(fs_, (std::vector<std::string>{"0", "200000000", "400000000", "600000000"}))
      << front->rest();
  EXPECT_EQ(fs_, rs) << right->rest();
  EXPECT_EQ(camera.waitExit(20000), std::optional<int>(0)) << camera.rest();
  EXPECT_EQ(front->waitExit(10000), std::optional<int>(0));
  EXPECT_EQ(right->waitExit(10000), std::optional<int>(0));
  // A broken folder: the node exits non-zero naming the file.
  fs::remove(dir / "back" / "000003.png");
  Process bad({binPath("modelcap-camera"), "--master", addr, "--param", "source=folder", "--param",
               "path=" + dir.string()});
  EXPECT_EQ(bad.waitExit(20000), std::optional<int>(1));
  EXPECT_NE(bad.rest().find((dir / "back").string()), std::string::npos) << bad.rest();
  master.signal(SIGTERM);
  master.waitExit(5000);
}
