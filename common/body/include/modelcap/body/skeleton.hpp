// The generic H-Anim skeleton (paper §2.1; H-Anim 1.1 / ISO/IEC 19774 level of articulation 1).
//
// Conventions (the project's, shared with the avatar builder and the exporters):
//   - metres; world +Y up; the figure faces +Z; the figure's left is +X; the soles are at y = 0.
//   - joint centres are given in world coordinates in the rest pose (as H-Anim does), and every
//     joint's rest frame is world-aligned for kinematics (see kinematics.hpp).
//   - `frame` is the anatomical frame of the joint in the rest pose (world_R_joint): x lateral
//     towards the figure's left, y along the segment pointing "up" in the neutral pose, z forward.
//     It is identity in the neutral pose and follows the bones in the capture pose; joint axes
//     (flexion, abduction, ...) are expressed in it.
//
// Joints (17, index order = parents first):
//   HumanoidRoot                 (no segment geometry in LOA 1; carries the root twist)
//   +- sacroiliac   : pelvis
//   |  +- l_hip : l_thigh - l_knee : l_calf - l_ankle : l_hindfoot
//   |  +- r_hip : r_thigh - r_knee : r_calf - r_ankle : r_hindfoot
//   +- vl5          : c7   (lumbar joint; carries the whole trunk up to the neck)
//      +- vc4       : c4   (mid-neck)
//      |  +- skullbase : skull
//      +- l_shoulder : l_upperarm - l_elbow : l_forearm - l_wrist : l_hand
//      +- r_shoulder : r_upperarm - r_elbow : r_forearm - r_wrist : r_hand
// Sites (end effectors): skull_tip, l/r_hand_tip, l/r_forefoot_tip, l/r_heel.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "modelcap/core/status.hpp"

namespace modelcap {

struct Joint {
  std::string name;     // H-Anim joint name, e.g. "l_elbow"
  std::string segment;  // H-Anim segment it moves, e.g. "l_forearm" (empty for HumanoidRoot)
  int parent = -1;      // index into Skeleton::joints(), -1 for the root
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // world, metres, rest pose
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();  // world_R_joint anatomical frame, rest
};

// An end-effector point fixed to a joint's segment (H-Anim Site), world coordinates at rest.
struct Site {
  std::string name;
  int joint = -1;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

enum class RestPose {
  kNeutral,  // H-Anim default: standing, arms hanging at the sides, legs parallel
  kCapture,  // the paper's capture pose: arms abducted (armpits visible), feet apart (crotch)
};

struct SkeletonOptions {
  double height_m = 1.75;  // sole to skull_tip
  RestPose pose = RestPose::kCapture;
  double armAbduction_deg = 40.0;  // capture pose: each arm rotated in the frontal plane
  double legAbduction_deg = 8.0;   // capture pose: each leg rotated in the frontal plane
  Status validate() const;
};

class Skeleton {
 public:
  // The generic LOA 1 skeleton built from the anthropometric table (fractions of stature,
  // after Drillis & Contini / Winter, tuned so a 1.75 m figure matches H-Anim's nominal centres).
  static Skeleton hanim(const SkeletonOptions& options = {});
  static Skeleton neutral(double height_m = 1.75);
  static Skeleton capture(double height_m = 1.75);

  const std::vector<Joint>& joints() const { return joints_; }
  const Joint& joint(int i) const { return joints_.at(static_cast<size_t>(i)); }
  int size() const { return static_cast<int>(joints_.size()); }
  std::optional<int> indexOf(std::string_view name) const;
  // Index of the joint that moves the named H-Anim segment ("l_forearm" -> l_elbow).
  std::optional<int> indexOfSegment(std::string_view segment) const;
  std::vector<int> children(int joint) const;
  // The child continuing the limb or spine (l_shoulder -> l_elbow, vl5 -> vc4), if any.
  std::optional<int> primaryChild(int joint) const;
  // Unit direction from the joint to its primary child or its distal site, zero if none.
  Eigen::Vector3d boneDirection(int joint) const;

  const std::vector<Site>& sites() const { return sites_; }
  std::optional<int> siteIndexOf(std::string_view name) const;

  // Sole (lowest site) to skull_tip, metres.
  double height() const;
  // Uniformly scaled about the world origin (the soles stay on y = 0) to the given height.
  Skeleton scaledToHeight(double height_m) const;
  // Length of the segment from `joint` to its primary child or distal site, metres.
  double segmentLength(int joint) const;

  // Moves joint centres (and optionally sites) to values from another source, e.g. a fitted
  // avatar. Names not given keep their centre; an unknown name is an error and changes nothing.
  // When `realignFrames` is set the anatomical frames are re-derived from the new bones.
  Status setCenters(const std::map<std::string, Eigen::Vector3d>& centers, bool realignFrames = true);
  Status setSites(const std::map<std::string, Eigen::Vector3d>& sites, bool realignFrames = true);
  // Sets each frame to the minimal rotation taking the neutral bone direction onto the current
  // one (identity for joints without a bone: HumanoidRoot and sacroiliac take their parent's).
  void alignFramesToBones();

  RestPose restPose() const { return pose_; }

 private:
  std::vector<Joint> joints_;
  std::vector<Site> sites_;
  std::vector<Eigen::Vector3d> neutralBone_;  // per joint: bone direction in the neutral pose
  std::vector<int> distalSite_;               // per joint: site ending a leaf joint's bone, or -1
  RestPose pose_ = RestPose::kNeutral;
};

}  // namespace modelcap
