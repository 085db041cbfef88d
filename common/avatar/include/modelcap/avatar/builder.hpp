// The avatar builder (paper sections 2.3-2.5): the generic H-Anim model deformed to the
// person seen in four orthogonal, calibrated views, its skeleton moved with it, texture-mapped
// from the images.
//
// Steps:
//  1. Model images I^M: the generic model rendered with each view's own calibration (mask,
//     segment labels, depth), and its features found by the same feature detector as the
//     person's, so both sides of every mapping have the same definitions.
//  2. 2D-to-2D (eq. 2-3, part_map.hpp): per view and part, the affine slice maps.
//  3. 2D-to-3D (eq. 4-6): each vertex x^M of the generic model, projected into a view, is
//     mapped to the person's image, back-projected at its own depth lambda_i (the camera z of
//     x^M: the paper's "orthogonal distance") and gives the displacement component
//     dx_i orthogonal to the view's axis. A vertex takes the part map of the region its
//     pixel belongs to in I^M when it is visible there (z-buffer), and of its own part when
//     hidden (its segment; trunk vertices by the view's limit rows), so a hidden flank still
//     gets the torso's slice, and the far limbs of side views, which are not labelled, get
//     nothing from them. The components are combined by least squares, sum_i P_i dx =
//     sum_i P_i dx_i with P_i the projector orthogonal to view i's axis: for the paper's four
//     orthogonal views exactly eq. 6 (front/back give x and y, left/right z and y, each the
//     mean of its estimates), and for other calibrated views the same criterion. A smoothness
//     term over the mesh edges (weight `smoothness`) keeps the field free of spikes and folds
//     and fills what no view constrains from the neighbours; the topology never changes, so
//     the mesh stays a closed, consistently oriented 2-manifold.
//  4. Skeleton: every joint centre and site moves by a local affine map fitted (weighted
//     least squares) to the displacements of the vertices around it, so the bones are the
//     person's; H-Anim names, hierarchy and skin weights are the generic model's. Under a
//     skirt or coat (no crotch in the front/back views) the silhouette says nothing about the
//     legs inside it (paper 2.5): the hips and knees are then placed from the body's
//     proportions, the ankles from the feet, and the avatar is PARTIAL with kAvatarLegsHidden.
//  5. Texture (texture.hpp, uv_atlas.hpp): an atlas of one chart per segment and box
//     direction, each texel from the
//     views that see its surface point, blended, gaps filled.
//  6. Beyond the paper (refine.hpp, `refine`): vertices move along their normals until the
//     projections agree with every given silhouette.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "modelcap/avatar/avatar.hpp"
#include "modelcap/avatar/part_map.hpp"
#include "modelcap/avatar/refine.hpp"
#include "modelcap/avatar/texture.hpp"
#include "modelcap/body/generic_model.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/features/features.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap {

// One view of the person, as the front end gives it.
struct AvatarInputView {
  Camera camera;
  cv::Mat image;          // CV_8UC3 BGR, the camera's size (texture; optional for the shape)
  cv::Mat mask;           // CV_8U 0/255, the person's silhouette, the camera's size
  ViewFeatures features;  // of this view, from the feature detector (labels, limits, status)
  // The key colour the segmenter used (BGR), to remove its spill from the texture; none:
  // estimated from the image's border.
  std::optional<cv::Vec3b> keyColour;
};

struct AvatarBuilderOptions {
  // A view is a role view (front, back, left, right) when its axis is within this of the
  // role's direction; other views are held out (not built from). Degrees.
  double maxRoleAngleDeg = 10.0;
  PartMapOptions partMap;
  // Weight of the edge smoothness against the per-view displacement estimates (1 per
  // view), for the displacement field of step 3.
  double smoothness = 0.3;
  int solverIterations = 400;  // conjugate gradient, displacement field
  // Rounds of fold repair: the vertices around turned-over triangles have their estimates'
  // weight multiplied by foldRepairWeight and the field is solved again.
  int foldRepairRounds = 5;
  double foldRepairWeight = 0.1;
  double solverTolerance = 1e-7;  // relative residual
  // A vertex is visible in a view when it lies within this of the model's depth buffer there.
  double visibilityTolerance_m = 0.015;
  // Skeleton: radius (Gaussian sigma, metres at the generic model's size) of the vertices a
  // joint's local affine map is fitted to, and the regularisation of that map towards a
  // translation (fraction of sigma^2).
  double jointSigma_m = 0.05;
  double jointRegularisation = 0.1;
  bool refine = true;
  RefineOptions refineOptions;
  TextureOptions texture;
  // Checks: statures of the views differing by more than this fraction make the avatar
  // PARTIAL (kAvatarViewsDisagree), by more than `failStatureSpread` FAILED.
  double statureSpread = 0.04;
  double failStatureSpread = 0.15;
  // A used view whose projection IoU is below this makes it PARTIAL (kAvatarPoorFit).
  double minFitIou = 0.85;
  // Triangles whose normal turned by more than 90 degrees: more than this fraction of the
  // mesh makes it PARTIAL (kAvatarMeshFolds).
  double maxFoldFraction = 0.002;
  FeatureOptions features;  // for the model images (the same as the person's detector)

  Status validate() const;
};

// Intermediate results, for tests, the evaluation and pictures.
struct AvatarBuildDetails {
  struct View {
    std::string name;
    ViewRole role = ViewRole::kFront;
    bool used = false;
    std::string note;    // why a view was not used
    RenderOutput model;  // I^M: the generic model's render
    ViewFeatures modelFeatures;
    ViewPartMaps maps;
    int constrainedVertices = 0;
  };
  std::vector<View> views;
  std::vector<Eigen::Vector3d> displacement;  // per vertex, after the solve (before refining)
  std::vector<uint8_t> constrainedAxes;       // per vertex: bit 0 x, 1 y, 2 z (from the views)
  int solverIterations = 0;
  std::vector<int> foldsRepaired;  // folded triangles found before each repair round
  RefineReport refine;
  TextureReport texture;
  double seconds = 0;  // wall time of build(); for reports only
};

class AvatarBuilder {
 public:
  // Uses `generic` (kept by reference: it must outlive the builder); default: genericModel().
  explicit AvatarBuilder(const AvatarBuilderOptions& options = {},
                         const BodyModel* generic = nullptr);
  ~AvatarBuilder();
  AvatarBuilder(const AvatarBuilder&) = delete;
  AvatarBuilder& operator=(const AvatarBuilder&) = delete;

  const AvatarBuilderOptions& options() const { return options_; }
  const BodyModel& generic() const { return *generic_; }

  // Builds the avatar from the views (any number; those with an orthogonal role are used,
  // the others held out and only measured). Never fails: a FAILED avatar says why.
  // The model images are kept for the cameras of the last call (a node builds again with the
  // same rig without rendering the model again).
  Avatar build(const std::vector<AvatarInputView>& views, AvatarBuildDetails* details = nullptr);

 private:
  struct Impl;
  AvatarBuilderOptions options_;
  const BodyModel* generic_;
  std::unique_ptr<Impl> impl_;
};

// The role of a camera when it is within maxAngleDeg of one, else nullopt.
std::optional<ViewRole> orthogonalRole(const Camera& camera, double maxAngleDeg);

// A BodyModel's mesh as a render mesh (labels = segment joint index, texture and UVs when
// given: per-vertex UVs after splitting the atlas seams).
RenderMesh toRenderMesh(const TriMesh& mesh, const cv::Mat& texture = {});

// Silhouette IoU of `mesh` rendered with `camera` against `mask`.
double projectionIou(const TriMesh& mesh, const Camera& camera, const cv::Mat& mask,
                     Renderer* renderer = nullptr);

}  // namespace modelcap
