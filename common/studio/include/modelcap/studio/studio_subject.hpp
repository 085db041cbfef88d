// The person the synthetic studio films: a rest mesh on an H-Anim skeleton (capture pose),
// its texture, linear-blend skinning weights and named 3D landmarks (paper §2.3's extremities
// and key points), all deterministic functions of a seed.
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "modelcap/body/kinematics.hpp"
#include "modelcap/body/skeleton.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap {

// A point fixed to a skeleton segment: rest world position (metres) and the joint whose
// segment carries it.
// It moves by LBS with `skinJoints`/`skinWeights` (the weights of the nearest surface vertex
// for the body subject, so a crease landmark such as the armpit follows the skin; rigidly
// with `joint` when skinJoints[0] < 0).
struct StudioLandmark {
  std::string name;  // head_top, l_hand_tip, r_hand_tip, l_foot, r_foot, l_heel, r_heel,
                     // l_armpit, r_armpit, crotch
  int joint = -1;
  Eigen::Vector3d rest = Eigen::Vector3d::Zero();
  std::array<int, 4> skinJoints{{-1, -1, -1, -1}};
  std::array<float, 4> skinWeights{{0.f, 0.f, 0.f, 0.f}};
};

struct StudioSubject {
  uint64_t seed = 0;
  std::string source;  // how it was made (e.g. "studio-ellipsoids")
  Skeleton skeleton;   // rest skeleton, capture pose
  // Rest mesh, world metres, +Y up, facing +Z; triangles counter-clockwise from outside.
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<Eigen::Vector2d> uvs;  // per vertex, (0,0) top-left of `texture`
  cv::Mat texture;                   // CV_8UC3 BGR albedo atlas
  // Per vertex: the joint whose segment the vertex belongs to (the part label, 1..16) and up
  // to 4 LBS influences (joint -1 = unused, weights sum to 1).
  std::vector<int> segment;
  std::vector<std::array<int, 4>> skinJoints;
  std::vector<std::array<float, 4>> skinWeights;
  std::vector<StudioLandmark> landmarks;

  Status validate() const;
};

// The subject for `seed` from common/body's parametric subjects (makeSubject: the generic
// model's closed surface fitted to the seed's skeleton, LBS weights, painted texture, surface
// landmarks). Stature, shape, clothing and colours vary with the seed.
Result<StudioSubject> makeBodySubject(uint64_t seed);
// A cheap stand-in: one textured ellipsoid per H-Anim segment, rigidly skinned (for quick
// tests; stature, girth and colours vary with the seed).
Result<StudioSubject> makeEllipsoidSubject(uint64_t seed);
// model "body" (default) or "ellipsoids".
Result<StudioSubject> makeStudioSubject(uint64_t seed, const std::string& model = "body");

// LBS-posed vertex positions: x = sum_i w_i world_T_segment[j_i] x_rest.
std::vector<Eigen::Vector3d> poseVertices(const StudioSubject& subject, const FkResult& fk);
// Landmarks in the pose (rigidly attached to their segment), same order as subject.landmarks.
std::vector<Eigen::Vector3d> poseLandmarks(const StudioSubject& subject, const FkResult& fk);

// A render mesh of the subject with the given vertex positions (labels = segment joint index).
void toRenderMesh(const StudioSubject& subject, const std::vector<Eigen::Vector3d>& positions,
                  RenderMesh* out);

// Wavefront OBJ (v, vt, f v/vt) + MTL referring to `textureFile` (a name beside the OBJ).
Status writeSubjectObj(const std::string& objPath, const std::string& mtlName,
                       const std::string& textureFile, const StudioSubject& subject);

}  // namespace modelcap
