// Scenes and measures shared by the segmenter tests and benchmark.
#pragma once

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "modelcap/camera/rigs.hpp"
#include "modelcap/evaluation/metrics.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/render/shapes.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap::segtest {

inline Camera frontCamera(int w = 640, int h = 480) {
  RigOptions o;
  o.width = w;
  o.height = h;
  return orthogonal4(o)[0];
}

inline RenderMesh colouredBox(const Eigen::Vector3f& a, const Eigen::Vector3f& b, cv::Vec3b bgr) {
  RenderMesh m = makeBox(a, b);
  m.vertexColours.assign(m.positions.size(), bgr);
  return m;
}

// A blocky person, 1.79 m tall, facing the front camera, feet on the floor, shifted by dx
// metres along X. Its left arm (image right) hangs away from the body: the gap between arm and
// torso opens downwards to the outside. Its right arm (image left) is akimbo: the hand back on
// the hip encloses a 0.10 x 0.32 m hole. The torso is a red/white checker.
inline RenderMesh blockPerson(float dx = 0.0f) {
  const Eigen::Vector3f o(dx, 0, 0);
  auto box = [&](Eigen::Vector3f a, Eigen::Vector3f b, cv::Vec3b c) {
    return colouredBox(a + o, b + o, c);
  };
  RenderMesh m = makeBox(Eigen::Vector3f(-0.18f, 0.88f, -0.1f) + o,
                         Eigen::Vector3f(0.18f, 1.5f, 0.1f) + o);  // torso
  m.textures.push_back(makeChecker(6, 16, cv::Vec3b(50, 50, 190), cv::Vec3b(210, 210, 210)));
  appendMesh(m, makeUvSphere(Eigen::Vector3f(0, 1.67f, 0) + o, 0.12f, 16, 24));         // head
  appendMesh(m, box({-0.03f, 1.48f, -0.04f}, {0.03f, 1.58f, 0.04f}, {120, 150, 200}));  // neck
  appendMesh(m, box({-0.17f, 0.0f, -0.07f}, {-0.03f, 0.9f, 0.07f}, {100, 120, 140}));   // legs
  appendMesh(m, box({0.03f, 0.0f, -0.07f}, {0.17f, 0.9f, 0.07f}, {100, 120, 140}));
  // Left arm (+X): shoulder and a hanging arm 7 cm from the torso.
  appendMesh(m, box({0.17f, 1.40f, -0.05f}, {0.33f, 1.48f, 0.05f}, {60, 140, 60}));
  appendMesh(m, box({0.25f, 0.86f, -0.05f}, {0.33f, 1.48f, 0.05f}, {60, 140, 60}));
  // Right arm (-X): akimbo loop.
  appendMesh(m, box({-0.38f, 1.40f, -0.05f}, {-0.17f, 1.48f, 0.05f}, {60, 140, 60}));
  appendMesh(m, box({-0.38f, 1.0f, -0.05f}, {-0.28f, 1.48f, 0.05f}, {60, 140, 60}));
  appendMesh(m, box({-0.38f, 1.0f, -0.05f}, {-0.17f, 1.08f, 0.05f}, {60, 140, 60}));
  return m;
}

// World points (at z = 0) inside the two gaps of blockPerson.
inline Eigen::Vector3d openGapPoint(float dx = 0.0f) {
  return {0.215 + dx, 1.1, 0.0};
}
inline Eigen::Vector3d enclosedHolePoint(float dx = 0.0f) {
  return {-0.225 + dx, 1.24, 0.0};
}

inline std::string outDir() {
  const std::filesystem::path dir =
      std::filesystem::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "segment_png";
  std::filesystem::create_directories(dir);
  return dir.string();
}

// Colour image with the truth boundary in yellow-ish, the estimate's mask errors tinted
// (missed: yellow, extra: magenta) and the chain in green.
inline cv::Mat overlay(const cv::Mat& colour, const cv::Mat& est, const cv::Mat& truth,
                       const std::vector<cv::Point>& chain) {
  cv::Mat out = colour.clone();
  for (int y = 0; y < out.rows; ++y) {
    for (int x = 0; x < out.cols; ++x) {
      const bool e = est.at<uint8_t>(y, x), t = truth.empty() ? e : truth.at<uint8_t>(y, x);
      if (t && !e) out.at<cv::Vec3b>(y, x) = {0, 255, 255};
      if (e && !t) out.at<cv::Vec3b>(y, x) = {255, 0, 255};
    }
  }
  for (const cv::Point& p : chain) out.at<cv::Vec3b>(p) = {0, 255, 0};
  return out;
}

// `img` cropped to `box` (grown by 8 px) and enlarged `zoom` times without smoothing.
inline cv::Mat zoomed(const cv::Mat& img, cv::Rect box, int zoom = 3) {
  box = cv::Rect(box.x - 8, box.y - 8, box.width + 16, box.height + 16) &
        cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat out;
  cv::resize(img(box), out, {}, zoom, zoom, cv::INTER_NEAREST);
  return out;
}

struct SceneResult {
  double iou = 0;
  BoundaryError be;
};

// Segments `colour` with `options` into `seg` and measures it against the `truth` mask: prints
// a line and writes the overlay (and a zoom of it) as outDir()/name.png. Nothing measured when
// the segmenter found no mask; callers check seg->status.
inline SceneResult segmentAndMeasure(const std::string& name, const cv::Mat& colour,
                                     const cv::Mat& truth, const SegmenterOptions& options,
                                     Segmentation* seg) {
  Segmenter(options).segment(colour, seg);
  SceneResult res;
  if (seg->mask.empty()) return res;
  res.iou = maskIou(seg->mask, truth);
  res.be = boundaryError(seg->mask, truth);
  std::printf("[segment] %-22s IoU %.4f  boundary mean %.3f px max %.2f px  area %d/%d  %s\n",
              name.c_str(), res.iou, res.be.mean, res.be.max, seg->area, cv::countNonZero(truth),
              seg->reason.c_str());
  const cv::Mat ov = overlay(colour, seg->mask, truth, seg->chain);
  cv::imwrite(outDir() + "/" + name + ".png", ov);
  cv::imwrite(outDir() + "/" + name + "_zoom.png", zoomed(ov, cv::boundingRect(truth)));
  return res;
}

}  // namespace modelcap::segtest
