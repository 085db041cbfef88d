// BVH (Biovision Hierarchy) motion files: a reader that never crashes on bad input and a writer.
//
// HIERARCHY: one ROOT, nested JOINTs and "End Site"s, each with an OFFSET from its parent and a
// CHANNELS list (any count 0..6, any order of X/Y/Zposition and X/Y/Zrotation).
// MOTION: "Frames: N", "Frame Time: dt" and N lines of channel values.
// A joint's local transform is T(t) * R where t is its OFFSET with every position channel
// replacing the matching component (so a 6-channel root's positions are absolute), and
// R = R(c1) R(c2) ... for the rotation channels in the order listed, angles in degrees.
// Units and axes are whatever the file uses; see motion.hpp for conversion and retargeting.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "modelcap/body/se3.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

const char* toString(BvhChannel c);

struct BvhJoint {
  std::string name;  // "End Site" entries are named "<parent>_End"
  int parent = -1;
  bool endSite = false;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // file units, parent frame
  std::vector<BvhChannel> channels;
  int firstChannel = 0;  // column of the first channel in BvhData::motion
  int line = 0;          // line of the ROOT/JOINT/End keyword (for messages)
};

struct BvhData {
  std::vector<BvhJoint> joints;  // depth-first order, parents before children
  double frameTime = 1.0 / 30.0;  // seconds
  Eigen::MatrixXd motion;        // frames x channels

  int numFrames() const { return static_cast<int>(motion.rows()); }
  int numChannels() const;
  std::optional<int> indexOf(std::string_view name) const;
  std::vector<int> children(int joint) const;
  // Local transform of a joint for a frame; frame < 0 gives the rest pose (all channels zero,
  // offsets only).
  SE3 localTransform(int joint, int frame) const;
  // Global transforms (file units and axes) of every joint, including end sites.
  std::vector<SE3> globalTransforms(int frame) const;
};

// Parses BVH text. Errors name the line: "bvh line 12: expected '{' after JOINT LeftArm".
Result<BvhData> parseBvh(std::string_view text);
Result<BvhData> readBvhFile(const std::string& path);

// BVH text for the data (joints written depth-first; 6 decimals).
std::string formatBvh(const BvhData& data);
Status writeBvhFile(const std::string& path, const BvhData& data);

// Rotation R(c1) R(c2) R(c3)... of the rotation channels of `channels` from `values` (degrees).
Eigen::Matrix3d bvhRotation(const std::vector<BvhChannel>& channels, const double* values);

}  // namespace modelcap
