// The synthetic studio: determinism (same command -> same bytes) and ground-truth consistency.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "modelcap/body/bvh.hpp"
#include "modelcap/body/motion.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/studio/studio_capture.hpp"

namespace fs = std::filesystem;
using namespace modelcap;

namespace {

fs::path tempDir(const std::string& name) {
  fs::path p =
      fs::temp_directory_path() / ("modelcap-test-studio-" + std::to_string(getpid())) / name;
  fs::remove_all(p);
  return p;
}

StudioOptions small(const std::string& motion = "arm-raise", int frames = 2) {
  StudioOptions o;
  o.subjectSeed = 7;
  o.width = 320;
  o.height = 240;
  o.motion = motion;
  o.frames = frames;
  return o;
}

// Relative path -> FNV-1a hash of every file under `dir`.
std::map<std::string, uint64_t> hashTree(const fs::path& dir) {
  std::map<std::string, uint64_t> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    auto bytes = readFile(e.path().string());
    EXPECT_TRUE(bytes.isOk());
    out[fs::relative(e.path(), dir).string()] = fnv1a64(*bytes);
  }
  return out;
}

}  // namespace

TEST(Studio, RenderTwiceGivesIdenticalFiles) {
  std::map<std::string, uint64_t> hashes[2];
  fs::path dirs[2];
  for (int run = 0; run < 2; ++run) {
    auto studio = Studio::create(small());
    ASSERT_TRUE(studio.isOk()) << studio.status().message();
    dirs[run] = tempDir(str("det", run));
    ASSERT_TRUE(writeStudioCapture(**studio, dirs[run].string()).isOk());
    hashes[run] = hashTree(dirs[run]);
  }
  EXPECT_EQ(hashes[0], hashes[1]);
  // The layout of docs/capture-folder.md.
  for (const char* f :
       {"calibration.yaml", "front/000000.png", "right/000001.png", "groundtruth/info.json",
        "groundtruth/skeleton.json", "groundtruth/labels.json", "groundtruth/joints.jsonl",
        "groundtruth/subject.obj", "groundtruth/subject.mtl", "groundtruth/subject_texture.png",
        "groundtruth/left/mask/000001.png", "groundtruth/left/labels/000001.png",
        "groundtruth/back/landmarks/000000.json"})
    EXPECT_TRUE(hashes[0].count(f)) << f;
  // The written folder is a valid capture folder.
  auto folder = openCaptureFolder(dirs[0].string());
  ASSERT_TRUE(folder.isOk()) << folder.status().message();
  EXPECT_EQ(folder->frames, 2);
  EXPECT_TRUE(verifyCaptureFolder(*folder).isOk());
}

TEST(Studio, DifferentSeedsGiveDifferentSubjects) {
  for (const char* model : {"body", "ellipsoids"}) {
    auto a = makeStudioSubject(1, model), b = makeStudioSubject(2, model);
    ASSERT_TRUE(a.isOk() && b.isOk()) << model;
    EXPECT_NE(a->skeleton.height(), b->skeleton.height()) << model;
    EXPECT_EQ(a->landmarks.size(), 10u);
    EXPECT_TRUE(a->validate().isOk());
  }
  EXPECT_FALSE(makeStudioSubject(1, "blob").isOk());
}

TEST(Studio, EllipsoidStandInHasTheSameGroundTruth) {
  auto o = small("arm-raise", 2);
  o.subjectModel = "ellipsoids";
  auto studio = Studio::create(o);
  ASSERT_TRUE(studio.isOk());
  StudioFrame f;
  ASSERT_TRUE((*studio)->frame(1, &f).isOk());
  for (const auto& v : f.views)
    for (const auto& j : v.joints) EXPECT_TRUE(j.inImage && j.onMask);
}

TEST(Studio, ProjectedJointsFallInsideTheMask) {
  auto studio = Studio::create(small("arm-raise", 3));
  ASSERT_TRUE(studio.isOk());
  StudioFrame f;
  for (int i = 0; i < (*studio)->frames(); ++i) {
    ASSERT_TRUE((*studio)->frame(i, &f).isOk());
    for (size_t v = 0; v < f.views.size(); ++v)
      for (size_t j = 0; j < f.views[v].joints.size(); ++j) {
        const ViewPoint& p = f.views[v].joints[j];
        EXPECT_TRUE(p.inImage) << "view " << v << " joint " << j;
        EXPECT_TRUE(p.onMask) << "view " << (*studio)->cameras()[v].name << " frame " << i
                              << " joint "
                              << (*studio)->model().skeleton().joint(static_cast<int>(j)).name
                              << " at " << p.pixel.transpose();
      }
  }
}

TEST(Studio, LandmarksStayOnTheSilhouetteWhileMoving) {
  auto studio = Studio::create(small("arm-raise", 5));
  ASSERT_TRUE(studio.isOk());
  StudioFrame f;
  const auto& names = (*studio)->subject().landmarks;
  for (int i = 0; i < (*studio)->frames(); ++i) {
    ASSERT_TRUE((*studio)->frame(i, &f).isOk());
    for (size_t v = 0; v < f.views.size(); ++v) {
      cv::Mat dil;
      cv::dilate(f.views[v].render.mask, dil, cv::Mat::ones(5, 5, CV_8U));
      for (size_t k = 0; k < names.size(); ++k) {
        const ViewPoint& p = f.views[v].landmarks[k];
        ASSERT_TRUE(p.inImage) << names[k].name;
        EXPECT_NE(dil.at<uchar>(int(std::lround(p.pixel.y())), int(std::lround(p.pixel.x()))), 0)
            << names[k].name << " view " << (*studio)->cameras()[v].name << " frame " << i;
      }
    }
  }
}

TEST(Studio, MaskEqualsRenderedNonBackground) {
  auto studio = Studio::create(small("still", 1));
  ASSERT_TRUE(studio.isOk());
  StudioFrame f;
  ASSERT_TRUE((*studio)->frame(0, &f).isOk());
  for (const auto& v : f.views) {
    const cv::Mat& m = v.render.mask;
    // Clean realism: the colour is exactly the blue screen wherever the mask is off ...
    cv::Mat bg;
    cv::inRange(v.render.colour, cv::Scalar(190, 80, 30), cv::Scalar(190, 80, 30), bg);
    cv::Mat notMask = (m == 0);
    EXPECT_EQ(cv::countNonZero(notMask & ~bg), 0);
    // ... and the labels and depth agree with the mask everywhere.
    EXPECT_EQ(cv::countNonZero((v.render.labels != 0) != (m != 0)), 0);
    EXPECT_EQ(cv::countNonZero((v.render.depth > 0) != (m != 0)), 0);
    EXPECT_GT(cv::countNonZero(m), 320 * 240 / 40);
    // Subject pixels are (almost all) different from the backdrop.
    EXPECT_LT(cv::countNonZero(bg & (m != 0)), cv::countNonZero(m) / 100);
  }
}

TEST(Studio, SurfaceLandmarksAreOnTheSilhouette) {
  auto studio = Studio::create(small("still", 1));
  ASSERT_TRUE(studio.isOk());
  StudioFrame f;
  ASSERT_TRUE((*studio)->frame(0, &f).isOk());
  const auto& names = (*studio)->subject().landmarks;
  const StudioView& front = f.views[0];
  for (size_t i = 0; i < names.size(); ++i) {
    const ViewPoint& p = front.landmarks[i];
    EXPECT_TRUE(p.inImage) << names[i].name;
    // Extremities and key points lie on or within 3 px of the front silhouette.
    cv::Mat dil;
    cv::dilate(front.render.mask, dil, cv::Mat::ones(7, 7, CV_8U));
    EXPECT_NE(dil.at<uchar>(int(std::lround(p.pixel.y())), int(std::lround(p.pixel.x()))), 0)
        << names[i].name;
  }
  // Capture pose: in the front view the subject's left hand (+X) is on the image right.
  const auto idx = [&](const char* n) {
    for (size_t i = 0; i < names.size(); ++i)
      if (names[i].name == n) return i;
    return size_t(0);
  };
  EXPECT_GT(front.landmarks[idx("l_hand_tip")].pixel.x(),
            front.landmarks[idx("r_hand_tip")].pixel.x());
  EXPECT_LT(front.landmarks[idx("head_top")].pixel.y(), front.landmarks[idx("crotch")].pixel.y());
}

TEST(Studio, StampsAreFrameIndexOverFps) {
  auto o = small("walk", 3);
  o.fps = 30;
  auto studio = Studio::create(o);
  ASSERT_TRUE(studio.isOk());
  EXPECT_EQ((*studio)->stampNs(0), 0);
  EXPECT_EQ((*studio)->stampNs(1), 33333333);
  EXPECT_EQ((*studio)->stampNs(3), 100000000);
}

TEST(Studio, BadOptionsAreClearErrors) {
  auto o = small();
  o.rig = "triangle";
  EXPECT_FALSE(Studio::create(o).isOk());
  o = small();
  o.motion = "dance";
  EXPECT_FALSE(Studio::create(o).isOk());
  o = small();
  o.realism = "foggy";
  EXPECT_FALSE(Studio::create(o).isOk());
  o = small();
  o.motion = "/nonexistent/file.bvh";
  auto r = Studio::create(o);
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("/nonexistent/file.bvh"), std::string::npos)
      << r.status().message();
  int w = 0, h = 0;
  EXPECT_FALSE(parseImageSize("640", &w, &h).isOk());
  EXPECT_TRUE(parseImageSize("320x240", &w, &h).isOk());
  EXPECT_EQ(w, 320);
}

TEST(Studio, ContactSheet) {
  auto studio = Studio::create(small("still", 1));
  ASSERT_TRUE(studio.isOk());
  fs::path dir = tempDir("sheet");
  ASSERT_TRUE(writeStudioCapture(**studio, dir.string()).isOk());
  auto sheet = makeContactSheet(dir.string());
  ASSERT_TRUE(sheet.isOk()) << sheet.status().message();
  EXPECT_EQ(sheet->cols, 640);
  EXPECT_EQ(sheet->rows, 480);
  SheetOptions so;
  so.layer = "labels";
  auto labels = makeContactSheet(dir.string(), so);
  ASSERT_TRUE(labels.isOk()) << labels.status().message();
  so.layer = "depth";
  EXPECT_FALSE(makeContactSheet(dir.string(), so).isOk());
  so.layer = "colour";
  so.frame = 5;
  EXPECT_FALSE(makeContactSheet(dir.string(), so).isOk());
}

// A BVH file of `frames` frames of the procedural walk, in its own temporary folder ("" when
// it could not be written).
std::string walkBvhFile(int frames, const std::string& folder) {
  const KinematicModel model(Skeleton::capture(1.7), DofSet::kFull);
  ProceduralOptions po;
  po.frames = frames;
  const BvhData bvh = clipToBvh(model, walkMotion(model, po));
  fs::path dir = tempDir(folder);
  fs::create_directories(dir);
  const std::string path = (dir / "walk.bvh").string();
  return writeBvhFile(path, bvh).isOk() ? path : std::string();
}

TEST(Studio, BvhMotionAndRingRig) {
  // A BVH written from the procedural walk, read back through retargeting.
  const std::string path = walkBvhFile(4, "bvh");
  ASSERT_FALSE(path.empty());
  auto o = small(path, 3);
  o.rig = "ring6";
  auto studio = Studio::create(o);
  ASSERT_TRUE(studio.isOk()) << studio.status().message();
  EXPECT_EQ((*studio)->frames(), 3);
  ASSERT_EQ((*studio)->cameras().size(), 6u);
  EXPECT_EQ((*studio)->cameras()[5].name, "cam05");
  StudioFrame f;
  ASSERT_TRUE((*studio)->frame(2, &f).isOk());
  for (const auto& v : f.views)
    for (const auto& j : v.joints) EXPECT_TRUE(j.inImage && j.onMask);
}

// A long take: start and stride pick the BVH file's frames (start, start + stride, ...), at
// the file's rate divided by the stride, before frames limits the count.
TEST(Studio, StartAndStridePickFramesOfALongBvhFile) {
  const std::string path = walkBvhFile(12, "bvh_stride");
  ASSERT_FALSE(path.empty());
  auto all = Studio::create(small(path, 0));
  ASSERT_TRUE(all.isOk()) << all.status().message();
  ASSERT_EQ((*all)->frames(), 12);
  auto o = small(path, 3);
  o.start = 4;
  o.stride = 3;
  auto picked = Studio::create(o);
  ASSERT_TRUE(picked.isOk()) << picked.status().message();
  ASSERT_EQ((*picked)->frames(), 3);  // 4, 7, 10 (13 would be past the end anyway)
  for (int i = 0; i < 3; ++i) {
    StudioFrame a, b;
    ASSERT_TRUE((*all)->frame(4 + 3 * i, &a).isOk());
    ASSERT_TRUE((*picked)->frame(i, &b).isOk());
    EXPECT_EQ(cv::countNonZero(a.views[0].render.mask != b.views[0].render.mask), 0) << i;
    // Stamps at the strided rate: frame i is (start-free) i x stride x the file's period.
    EXPECT_EQ((*picked)->stampNs(i), (*all)->stampNs(3 * i)) << i;
  }
  // What is wrong is said.
  o.start = 12;
  auto past = Studio::create(o);
  ASSERT_FALSE(past.isOk());
  EXPECT_NE(past.status().message().find("past its end"), std::string::npos)
      << past.status().message();
  o.start = 0;
  o.stride = 0;
  EXPECT_FALSE(Studio::create(o).isOk());
  auto walk = small("walk", 3);
  walk.stride = 2;
  auto generated = Studio::create(walk);
  ASSERT_FALSE(generated.isOk());
  EXPECT_NE(generated.status().message().find("BVH file"), std::string::npos);
}
