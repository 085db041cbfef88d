// Motion for the H-Anim model: clips of poses, BVH import (retargeting) and export, and the
// deterministic procedural motions used by the synthetic studio and the tests.
#pragma once

#include <string>
#include <vector>

#include "modelcap/body/bvh.hpp"
#include "modelcap/body/kinematics.hpp"

namespace modelcap {

// A sequence of poses of one KinematicModel at a fixed rate.
struct MotionClip {
  double fps = 25.0;
  std::vector<Pose> frames;
  double duration() const { return frames.empty() ? 0.0 : (frames.size() - 1) / fps; }
};

enum class BvhUnits { kAuto, kMetres, kCentimetres, kMillimetres, kInches, kFeet, kCmuAsf };
// Metres per file unit (kCmuAsf: the CMU ASF/AMC unit, inches / 0.45); 0 for kAuto.
double metresPerUnit(BvhUnits units);

enum class BvhUp { kAuto, kY, kZ };

struct RetargetOptions {
  // File units. kAuto picks the unit that makes the rest-pose figure closest to 1.7 m tall
  // (log scale) among m, cm, mm, inches, feet and CMU ASF units.
  BvhUnits units = BvhUnits::kAuto;
  // Up axis of the file. kAuto takes the coordinate axis nearest to root -> head in the rest
  // pose (+Y when no head joint is found). The figure's left (from the hips or shoulders) is
  // then snapped to a coordinate axis and mapped to +X, so the figure faces +Z.
  BvhUp up = BvhUp::kAuto;
  // Scale the root's travel by (our hip height / the file's hip height); otherwise 1.
  bool scaleRootToSkeleton = true;
  // The file's floor is at height 0 (usual for mocap). Otherwise the first frame's root is
  // placed at our rest root and only its displacement is kept.
  bool floorAtZero = true;
  bool clampToLimits = true;
};

// Describes how a file was interpreted, for logs and tests.
struct RetargetReport {
  double metresPerUnit = 1.0;
  Eigen::Matrix3d ours_R_file = Eigen::Matrix3d::Identity();  // axis conversion
  std::vector<std::pair<std::string, std::string>> mapping;  // (H-Anim joint, file joint)
};

// Name of the file joint that drives an H-Anim joint, recognising H-Anim names, CMU-style
// names (Hips, LeftUpLeg, LeftLeg, LeftFoot, LowerBack, Spine, Spine1, Neck, Neck1, Head,
// LeftShoulder, LeftArm, LeftForeArm, LeftHand, ...), Mixamo names (any "prefix:" such as
// "mixamorig:" is ignored) and the older Biovision names (LeftHip, LeftKnee, LeftAnkle,
// LeftCollar, LeftShoulder, LeftElbow, LeftWrist, Chest). Case-insensitive.
std::vector<std::pair<std::string, int>> mapBvhJoints(const BvhData& bvh, const Skeleton& skeleton);

// Retargets a BVH motion onto the model. For every mapped joint the world rotation of the file
// bone relative to its rest pose is applied to our bone after a fixed rest correction (the
// minimal rotation taking our rest bone direction onto the file's rest bone direction), so
// rest-pose differences (T-pose vs our capture or neutral pose) cancel. Unmapped joints follow
// their parent. Angles are then projected onto the model's DOFs.
Result<MotionClip> retargetBvh(const BvhData& bvh, const KinematicModel& model,
                               const RetargetOptions& options = {}, RetargetReport* report = nullptr);

// BVH of a clip on the model's skeleton: H-Anim joint names, the model's rest pose as the BVH
// rest pose, root channels "Xposition Yposition Zposition Zrotation Xrotation Yrotation",
// other joints "Zrotation Xrotation Yrotation", End Sites at the skeleton's sites, lengths in
// file units (`unitsPerMetre`, default centimetres), +Y up, facing +Z.
BvhData clipToBvh(const KinematicModel& model, const MotionClip& clip, double unitsPerMetre = 100.0);

// The clip with `frames` frames before it that go from the model's rest pose (the capture
// pose) to the clip's first frame (smooth in time; the angles interpolated, the root's centre
// linearly and its orientation by slerp), so a tracker that starts from the capture pose can
// follow any motion.
MotionClip withLeadIn(const KinematicModel& model, const MotionClip& clip, int frames);
// Removes the root's horizontal travel (its centre's x and z relative to the first frame), so
// a walk stays where the cameras see it (a treadmill); heights, turns and angles stay.
void centreClip(const KinematicModel& model, MotionClip* clip);

// Procedural motions: deterministic functions of the frame index, in anatomical angles (so they
// look the same on the neutral and capture skeletons), clamped to the limits, the root starting
// at the rest position. DOFs the model lacks are skipped.
struct ProceduralOptions {
  int frames = 100;
  double fps = 25.0;
  Status validate() const;
};
// The paper's Fig. 7 arm movement: both arms raised sideways in the frontal plane from the rest
// abduction to 150 degrees and lowered again over the clip.
MotionClip armRaiseMotion(const KinematicModel& model, const ProceduralOptions& options = {});
MotionClip walkMotion(const KinematicModel& model, const ProceduralOptions& options = {});  // 1.2 m/s, +Z
MotionClip runMotion(const KinematicModel& model, const ProceduralOptions& options = {});   // 3 m/s, +Z
MotionClip jumpMotion(const KinematicModel& model, const ProceduralOptions& options = {});  // vertical

}  // namespace modelcap
