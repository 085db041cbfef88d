// The generic model's surface (paper §2.1: an articulated H-Anim skeleton with a polygonal mesh
// attached to the segments), made procedurally and deterministically by the project.
//
// Construction: the body is an implicit function f(x) < 0 inside, the polynomial smooth union of
// per-part fields of swept generalized cylinders (elliptical / superelliptical cross-sections
// whose radii follow anthropometric profiles along each bone: torso with hips, buttocks, belly,
// chest and shoulders; neck; skull + jaw + nose; tapering thighs and calves; feet with heel, ball
// and toes; flattened hand paddles with a thumb), all placed from the skeleton's joint centres.
// It is polygonized by marching tetrahedra on a regular grid (Freudenthal split of each cube,
// shared edge vertices) which yields a closed, consistently oriented 2-manifold, then Taubin-
// decimated by link-condition edge collapses to ~20 000 triangles, Taubin-smoothed and
// projected back onto the implicit surface (topology unchanged by the last two).
//
// Per vertex:
//   segment: the part whose field is lowest (the "nearest bone"), the torso split into pelvis /
//            trunk at the waist;
//   skin:    softmin of the part fields (sigma ~ 2 cm), restricted to the vertex's joint, its
//            parent and its children (so thighs never pull on each other), at most 4, sum 1;
//   uvs:     a front/back orthographic atlas: u in [0, 0.5) is the front view (x left to right
//            as seen from the front camera: world -x..+x), u in [0.5, 1] the back view (mirrored,
//            as seen from behind), v = (ymax - y) / (ymax - ymin) (image rows, head at the top).
//            A vertex goes to the front chart when its normal has z >= 0. `cornerUvs` put all
//            corners of a triangle into the chart of its face normal, so textures have no
//            smeared seam triangles (see splitUvSeams for renderers taking per-vertex UVs).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "modelcap/body/mesh.hpp"
#include "modelcap/body/skeleton.hpp"

namespace modelcap {

// Shape of one person beyond the skeleton: girths as factors of the generic profile (1 = the
// generic model), widths in metres added to the generic ones.
struct BodyShape {
  double torsoGirth = 1.0, chestGirth = 1.0, hipGirth = 1.0;
  double belly = 0.0;     // metres added to the front of the abdomen
  double buttocks = 0.0;  // metres added to the back of the pelvis
  double armGirth = 1.0, forearmGirth = 1.0, thighGirth = 1.0, calfGirth = 1.0;
  double neckGirth = 1.0, headSize = 1.0, handSize = 1.0, footSize = 1.0;
};

enum class LowerGarment { kTrousers, kShorts, kSkirt };

// Clothing as geometry changes of the implicit body (colours are in subject.hpp).
struct ClothingGeometry {
  LowerGarment lower = LowerGarment::kTrousers;
  double skirtHem = 0.45;     // skirt: hem height as a fraction of hip height (0.45 ~ below knee)
  double skirtFlare = 0.10;   // skirt: extra hem radius, metres
  bool longCoat = false;      // a coat from the shoulders to below the hips
  double coatHem = 0.62;      // coat: hem height as a fraction of hip height
  bool looseSleeves = false;  // forearms widened towards the wrist
  bool longSleeves = true;    // (appearance) sleeves down to the wrist
  double clothThickness = 0.006;  // trousers/shirt offset, metres
};

// The front/back orthographic atlas (see the top of this file).
struct FrontBackAtlas {
  double xmin = -1, xmax = 1, ymin = 0, ymax = 2;
  // UV of world point p in the front (true) or back chart.
  Eigen::Vector2d uv(const Eigen::Vector3d& p, bool front) const;
};

struct BodyMeshOptions {
  double voxel_m = 0.0125;      // marching-tetrahedra grid step
  int targetTriangles = 20000;  // edge-collapse decimation target
  int smoothIterations = 4;     // Taubin passes
  int projectIterations = 2;    // Newton steps back onto the implicit surface after smoothing
  double blend_m = 0.022;       // smooth-union radius between parts
  double skinSigma_m = 0.02;    // LBS falloff
};

struct BodyModel {
  Skeleton skeleton;  // the rest skeleton the mesh was built on (capture pose)
  TriMesh mesh;       // closed manifold surface with labels, weights and UVs
  FrontBackAtlas atlas;
};

// The implicit body: value < 0 inside, approximately a signed distance (metres) near the surface.
class ImplicitBody {
 public:
  ImplicitBody(const Skeleton& skeleton, const BodyShape& shape, const ClothingGeometry& clothing,
               double blend_m = 0.022);
  double value(const Eigen::Vector3d& p) const;
  // Per-part values at p (one entry per part) and each part's label joint(s).
  int numParts() const;
  void partValues(const Eigen::Vector3d& p, std::vector<double>* values) const;
  // Label joint of part `i` at point p (the torso parts split at the waist).
  int partJoint(int i, const Eigen::Vector3d& p) const;
  // Skin weights of part i at p over joints: (joint, share) pairs summing to 1.
  void partJointShares(int i, const Eigen::Vector3d& p,
                       std::vector<std::pair<int, double>>* out) const;
  Eigen::Vector3d boundsMin() const { return lo_; }
  Eigen::Vector3d boundsMax() const { return hi_; }

  struct Part;
  struct Impl;

 private:
  std::shared_ptr<const Impl> impl_;
  Eigen::Vector3d lo_, hi_;
};

// Polygonizes `body` and fills labels, weights, normals and UVs for `skeleton`.
BodyModel buildBodyModel(const Skeleton& skeleton, const BodyShape& shape = {},
                         const ClothingGeometry& clothing = {},
                         const BodyMeshOptions& options = {});

// The generic model: Skeleton::capture(1.75) with the generic shape and trousers (cached).
const BodyModel& genericModel();

}  // namespace modelcap
