// Capture folders: round trip and every error the reader reports (naming the file).
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/camera/calibration_io.hpp"
#include "modelcap/camera/rigs.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/studio/capture_folder.hpp"

namespace fs = std::filesystem;
using namespace modelcap;

namespace {

fs::path tempDir(const std::string& name) {
  fs::path p =
      fs::temp_directory_path() / ("modelcap-test-capture-" + std::to_string(getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

std::vector<Camera> smallRig() {
  RigOptions o;
  o.width = 32;
  o.height = 24;
  return orthogonal4(o);
}

cv::Mat pattern(int w, int h, int seed) {
  cv::Mat m(h, w, CV_8UC3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      m.at<cv::Vec3b>(r, c) = cv::Vec3b(uchar(r * 7 + seed), uchar(c * 5), uchar(seed * 31));
  return m;
}

// A folder with `frames` frames in every view.
fs::path makeFolder(const std::string& name, int frames) {
  fs::path dir = tempDir(name);
  auto w = CaptureWriter::create(dir.string(), smallRig());
  EXPECT_TRUE(w.isOk()) << w.status().message();
  for (int v = 0; v < 4; ++v)
    for (int f = 0; f < frames; ++f)
      EXPECT_TRUE(w->write(v, f, pattern(32, 24, v * 10 + f)).isOk());
  return dir;
}

}  // namespace

TEST(CaptureFolder, RoundTrip) {
  fs::path dir = makeFolder("roundtrip", 3);
  EXPECT_TRUE(fs::exists(dir / "calibration.yaml"));
  EXPECT_TRUE(fs::exists(dir / "front" / "000002.png"));
  auto folder = openCaptureFolder(dir.string());
  ASSERT_TRUE(folder.isOk()) << folder.status().message();
  EXPECT_EQ(folder->frames, 3);
  ASSERT_EQ(folder->cameras.size(), 4u);
  EXPECT_EQ(folder->cameras[1].name, "left");
  for (int v = 0; v < 4; ++v)
    for (int f = 0; f < 3; ++f) {
      auto img = readCaptureImage(*folder, v, f);
      ASSERT_TRUE(img.isOk()) << img.status().message();
      EXPECT_EQ(cv::norm(*img, pattern(32, 24, v * 10 + f), cv::NORM_INF), 0.0);
    }
  EXPECT_TRUE(verifyCaptureFolder(*folder).isOk());
  // Selected views keep the requested order.
  CaptureOpenOptions o;
  o.views = {"back", "front"};
  auto sel = openCaptureFolder(dir.string(), o);
  ASSERT_TRUE(sel.isOk());
  EXPECT_EQ(sel->cameras[0].name, "back");
  EXPECT_EQ(sel->viewIndex("front"), 1);
}

TEST(CaptureFolder, CalibrationRoundTripIsExact) {
  fs::path dir = makeFolder("calib", 1);
  auto folder = openCaptureFolder(dir.string());
  ASSERT_TRUE(folder.isOk());
  const auto rig = smallRig();
  for (size_t i = 0; i < rig.size(); ++i) {
    EXPECT_EQ(folder->cameras[i].K, rig[i].K);
    EXPECT_EQ(folder->cameras[i].R, rig[i].R);
    EXPECT_EQ(folder->cameras[i].t, rig[i].t);
  }
}

TEST(CaptureFolder, MissingCalibrationNamesTheFile) {
  fs::path dir = makeFolder("nocalib", 1);
  fs::remove(dir / "calibration.yaml");
  auto r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find((dir / "calibration.yaml").string()), std::string::npos)
      << r.status().message();
}

TEST(CaptureFolder, MissingFolderOrEmptyView) {
  fs::path dir = makeFolder("emptyview", 2);
  fs::remove_all(dir / "left");
  auto r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find((dir / "left").string()), std::string::npos)
      << r.status().message();
  fs::create_directories(dir / "left");
  r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("has no images"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find((dir / "left").string()), std::string::npos);
}

TEST(CaptureFolder, MismatchedFrameCounts) {
  fs::path dir = makeFolder("mismatch", 3);
  fs::remove(dir / "back" / "000002.png");
  auto r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("mismatched frame counts"), std::string::npos)
      << r.status().message();
  EXPECT_NE(r.status().message().find((dir / "back").string()), std::string::npos);
}

TEST(CaptureFolder, GapInFramesNamesTheMissingFile) {
  fs::path dir = makeFolder("gap", 3);
  fs::remove(dir / "right" / "000001.png");
  auto r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find((dir / "right" / "000001.png").string()), std::string::npos)
      << r.status().message();
}

TEST(CaptureFolder, UnreadableImageNamesTheFile) {
  fs::path dir = makeFolder("unreadable", 2);
  const std::string bad = (dir / "left" / "000001.png").string();
  ASSERT_TRUE(writeFileAtomic(bad, "this is not a png").isOk());
  auto r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find(bad), std::string::npos) << r.status().message();
  // A PNG with a valid header but a corrupt body passes open and fails on read.
  auto good = readFile((dir / "left" / "000000.png").string());
  ASSERT_TRUE(good.isOk());
  ASSERT_TRUE(writeFileAtomic(bad, good->substr(0, 40)).isOk());
  auto folder = openCaptureFolder(dir.string());
  ASSERT_TRUE(folder.isOk()) << folder.status().message();
  auto img = readCaptureImage(*folder, 1, 1);
  ASSERT_FALSE(img.isOk());
  EXPECT_NE(img.status().message().find(bad), std::string::npos) << img.status().message();
  EXPECT_FALSE(verifyCaptureFolder(*folder).isOk());
}

TEST(CaptureFolder, ImageSizeDiffersFromCalibration) {
  fs::path dir = makeFolder("size", 1);
  const std::string bad = (dir / "back" / "000000.png").string();
  ASSERT_TRUE(cv::imwrite(bad, pattern(16, 12, 1)));
  auto r = openCaptureFolder(dir.string());
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find(bad), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("16x12"), std::string::npos);
  EXPECT_NE(r.status().message().find("32x24"), std::string::npos);
  // Without the header check, reading finds it.
  CaptureOpenOptions o;
  o.checkHeaders = false;
  auto folder = openCaptureFolder(dir.string(), o);
  ASSERT_TRUE(folder.isOk());
  auto img = readCaptureImage(*folder, 2, 0);
  ASSERT_FALSE(img.isOk());
  EXPECT_NE(img.status().message().find(bad), std::string::npos);
}

TEST(CaptureFolder, UnknownViewAndWriterChecks) {
  fs::path dir = makeFolder("views", 1);
  CaptureOpenOptions o;
  o.views = {"top"};
  auto r = openCaptureFolder(dir.string(), o);
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("'top'"), std::string::npos);
  auto w = CaptureWriter::create(dir.string(), smallRig());
  ASSERT_TRUE(w.isOk());
  EXPECT_FALSE(w->write(0, 0, pattern(10, 10, 0)).isOk());
  EXPECT_FALSE(w->write(7, 0, pattern(32, 24, 0)).isOk());
  EXPECT_FALSE(openCaptureFolder((dir / "nope").string()).isOk());
}
