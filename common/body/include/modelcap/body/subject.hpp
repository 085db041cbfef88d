// Parametric subjects for the synthetic studio (paper §2.5: "approximately twenty individuals
// wearing a variety of clothing"). A seed gives one person, bit-identical on every call: the
// subject's own skeleton and mesh are the ground truth the pipeline is measured against.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "modelcap/body/generic_model.hpp"
#include "modelcap/body/mesh.hpp"
#include "modelcap/body/skeleton.hpp"

namespace modelcap {

enum class Pattern { kPlain, kStripes, kChecks };

// Colours are BGR (OpenCV order), 0..255.
struct Appearance {
  cv::Vec3b skin{140, 170, 220}, hair{30, 40, 60}, eyes{60, 50, 40}, lips{90, 90, 170};
  cv::Vec3b shirt{160, 90, 40}, shirt2{230, 230, 230}, lower{70, 50, 40}, lower2{40, 30, 20};
  cv::Vec3b shoes{30, 30, 30}, coat{60, 80, 110}, print{40, 200, 240};
  Pattern shirtPattern = Pattern::kPlain, lowerPattern = Pattern::kPlain;
  double patternPeriod_m = 0.05;
  bool longHair = false;
  int printShape = 0;  // 0 circle, 1 star-ish polygon, 2 text band: the shirt-front print
};

// Everything that defines a subject (what makeSubject draws from the seed).
struct SubjectParams {
  uint64_t seed = 0;
  double height_m = 1.75;
  double legLength = 1.0, armLength = 1.0, torsoLength = 1.0;  // factors of the generic bones
  double shoulderWidth_m = 0.0, hipWidth_m = 0.0;  // added to each side's joint offset from x = 0
  BodyShape shape;
  ClothingGeometry clothing;
  Appearance appearance;
};

// Points on the subject's surface in the rest (capture) pose, world metres, from the mesh:
//   headTop: highest skull vertex; hand tips: hand vertex farthest along wrist->hand_tip;
//   toes / heels: foot vertices farthest forward / back near the sole;
//   armpits: first exit of the ray from the shoulder centre along the bisector of "down" and the
//            upper-arm direction (the crease between arm and torso seen from the front);
//   crotch: first exit of the ray straight down from the midpoint of the hip centres.
struct Landmarks {
  Eigen::Vector3d headTop, leftHandTip, rightHandTip;
  Eigen::Vector3d leftToe, rightToe, leftHeel, rightHeel;  // on the sole, front / back
  Eigen::Vector3d leftArmpit, rightArmpit;  // crease where the upper arm meets the torso
  Eigen::Vector3d crotch;                   // where the legs meet the torso (skirts: the hem)
};

struct Subject {
  SubjectParams params;
  BodyModel body;   // skeleton (ground-truth joint centres), mesh, atlas
  cv::Mat texture;  // CV_8UC3 BGR, textureSize^2, in body.atlas
  Landmarks landmarks;
  std::string describe() const;  // one line: height, clothing, patterns
};

// Random but deterministic parameters for a seed (heights 1.50-1.95 m).
SubjectParams subjectParams(uint64_t seed);
Subject makeSubject(const SubjectParams& params, const BodyMeshOptions& options = {},
                    int textureSize = 1024);
Subject makeSubject(uint64_t seed);

// The subject's skeleton: Skeleton::capture with bones scaled, shoulders/hips widened, then
// scaled to the height.
Skeleton subjectSkeleton(const SubjectParams& params);
// Paints the appearance into the atlas of `body` (baked from the mesh's 3D positions).
cv::Mat paintTexture(const BodyModel& body, const ClothingGeometry& clothing,
                     const Appearance& look, int size = 1024);
Landmarks findLandmarks(const BodyModel& body);

enum class PreviewView { kFront, kLeft, kBack, kRight };
// Orthographic flat/lambert-shaded picture of a textured mesh (z-buffered), `height` pixels tall,
// for people to look at; a texture may be empty (grey).
cv::Mat previewImage(const TriMesh& mesh, const cv::Mat& texture, PreviewView view,
                     int height = 600);
// Front, left, back and right previews side by side.
cv::Mat previewSheet(const TriMesh& mesh, const cv::Mat& texture, int height = 600);

}  // namespace modelcap
