// The synthetic studio (DESIGN.md "camera", paper §2.2): a parametric subject moved by a
// motion, filmed by a calibrated rig against a blue screen by the deterministic renderer,
// with the ground truth beside every frame (masks, part labels, depth, joints, landmarks).
//
// Time: frame i has stamp round(i * 1e9 / fps) ns from a start time 0, so a replay of the
// same options gives the same stamps. Same options -> same bytes on every run.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "modelcap/body/kinematics.hpp"
#include "modelcap/body/motion.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/studio/studio_subject.hpp"

namespace modelcap {

struct StudioOptions {
  uint64_t subjectSeed = 1;
  std::string subjectModel =
      "body";                       // body (common/body makeSubject) | ellipsoids (quick stand-in)
  std::string rig = "orthogonal4";  // "orthogonal4" (front, left, back, right) or "ringN"
  int width = 640, height = 480;
  // "" or "still": the capture pose (arms out, feet apart); "arm-raise", "walk", "run",
  // "jump": the procedural motions; anything ending in ".bvh": a BVH file retargeted.
  std::string motion;
  int frames = 0;     // 0: 1 for a still, 100 for procedural motions, the file's for a BVH
  double fps = 25.0;  // procedural / still; a BVH keeps its own frame time
  std::string realism = "clean";  // clean | studio | harsh (seeded by the subject seed)
  // Frames in the capture pose's blend into the motion's first frame before it (withLeadIn),
  // so a tracker starting from the capture pose can follow any motion. Not counted in `frames`.
  int leadIn = 0;
  bool centre = false;  // keep the subject where it started (the root's horizontal travel removed)
  // A BVH file: begin at its frame `start`, then take every `stride`-th frame (the clip's
  // rate divided by it), before `frames` limits the count. Long motion-capture takes.
  int start = 0;
  int stride = 1;

  Status validate() const;
};

// "640x480" -> width, height.
Status parseImageSize(const std::string& text, int* width, int* height);
// The named rig ("orthogonal4", "ringN") at the given image size, cameras 4 m from the
// subject's axis at kStudioAimHeight, seeing kStudioVerticalCoverage metres of height there.
inline constexpr double kStudioAimHeight = 1.15;
inline constexpr double kStudioVerticalCoverage = 2.5;
Result<std::vector<Camera>> makeRig(const std::string& rig, int width, int height);

// A 3D point seen in one view: distorted pixel, camera depth (metres), whether it projects
// inside the image, and whether the rendered surface at that pixel is within `kVisibleTol`
// of it (for surface landmarks: not occluded).
struct ViewPoint {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double depth = 0.0;
  bool inImage = false;
  bool visible = false;
  bool onMask = false;  // the mask is set at the nearest pixel
};
inline constexpr double kVisibleTol = 0.03;  // metres

struct StudioView {
  RenderOutput render;               // colour (with realism), mask, labels, depth
  std::vector<ViewPoint> joints;     // per skeleton joint
  std::vector<ViewPoint> landmarks;  // per subject landmark
};

struct StudioFrame {
  int index = 0;
  int64_t stampNs = 0;
  Pose pose;
  std::vector<Eigen::Vector3d> jointPositions;    // world, metres, per skeleton joint
  std::vector<Eigen::Matrix3d> localRotations;    // H-Anim Joint rotation (kinematics.hpp)
  std::vector<Eigen::Matrix3d> segmentRotations;  // world_T_segment rotation (rest -> posed)
  std::vector<Eigen::Vector3d> landmarks;         // world, per subject landmark
  std::vector<StudioView> views;                  // per camera (empty when not rendered)
};

class Studio {
 public:
  static Result<std::unique_ptr<Studio>> create(const StudioOptions& options);
  ~Studio();

  const StudioOptions& options() const { return options_; }
  const std::vector<Camera>& cameras() const { return cameras_; }
  const StudioSubject& subject() const { return subject_; }
  const KinematicModel& model() const { return *model_; }
  int frames() const { return static_cast<int>(clip_.frames.size()); }
  double fps() const { return clip_.fps; }
  int64_t stampNs(int frame) const;

  // Pose, joints and landmarks of a frame, and (when `render`) every view.
  Status frame(int index, StudioFrame* out, bool render = true);

 private:
  Studio() = default;
  StudioOptions options_;
  std::vector<Camera> cameras_;
  StudioSubject subject_;
  std::unique_ptr<KinematicModel> model_;
  MotionClip clip_;
  RenderOptions renderOptions_;
  Renderer renderer_;
  RenderMesh mesh_;
};

// Projects world points into a rendered view (visibility from its depth, mask lookup).
std::vector<ViewPoint> projectPoints(const Camera& camera,
                                     const std::vector<Eigen::Vector3d>& points,
                                     const RenderOutput& render);

// Part-label ids of the studio: id = skeleton joint index of the segment (1..16), 0 background.
// Returns (id, segment name, joint name) rows, background first.
struct PartLabel {
  int id;
  std::string segment, joint;
};
std::vector<PartLabel> partLabelTable(const Skeleton& skeleton);

}  // namespace modelcap
