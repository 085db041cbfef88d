// Texture mapping from the captured images (paper section 2.4: "texture mapped using the
// known correspondence between model vertices and the captured 2D images").
//
// The atlas is the mesh's UV layout (the builder's: uv_atlas.hpp). Every texel inside a
// triangle's corner UVs gets its surface point and normal on the avatar; each view that sees
// the point (in the image, not hidden in the avatar's own z-buffer, inside the person's
// silhouette and away from its rim, where the backdrop mixes in) contributes its colour,
// weighted by how squarely it sees the surface (cos^cosPower of the angle between the normal
// and the view ray) and by the distance from the silhouette's rim
// and from occluding edges, so neighbouring views blend without seams. The rim band is
// despilled first (the key's dominant channel limited to the others). Texels no view sees
// confidently (hidden, grazing, near rims) take the colour of the surface around them: each
// vertex's colour from its confident texels, spread over the mesh to the vertices no view
// saw. The space between the charts is filled from their edges by pull-push, so filtering the
// atlas never mixes in a grey gutter.
//
// Lighting: lamps beside the cameras (the synthetic studio's, and many real rigs') light
// every view differently: a surface facing between two cameras is dimmer in both than in a
// camera facing it. Blending such views gives a texture darker than any view facing the
// surface. The views' shared lighting is estimated from the surface points several views see:
// shading s = ambient + (1 - ambient) max(0, n_cam . l), l a direction in the camera frame,
// fitted (log-intensity ratios between the views, so the albedo cancels) over a grid of
// directions and ambient levels, then refined. When it explains the differences between the
// views clearly better than no view dependence at all (lights fixed in the room), the colours
// are divided by their shading before blending, so the atlas is the albedo and the avatar is
// drawn lit by that light (CameraLighting); otherwise the atlas keeps the shading as seen.
#pragma once

#include <algorithm>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "modelcap/body/mesh.hpp"
#include "modelcap/camera/camera.hpp"

namespace modelcap {

// The lighting the views share (see above). With `estimated` false the atlas holds the
// colours as the cameras saw them: draw it unlit.
struct CameraLighting {
  bool estimated = false;
  double ambient = 1.0;  // share of the light that does not depend on the normal, 0..1
  Eigen::Vector3d direction{0, 0, -1};  // unit, camera frame, towards the light
  // Weighted RMS of the log-intensity differences between views, with this model and with
  // none (view-independent shading).
  double residual = 0, residualFlat = 0;
  double shading(const Eigen::Vector3d& normalInCamera) const {
    return ambient + (1 - ambient) * std::max(0.0, normalInCamera.dot(direction));
  }
};

struct TextureOptions {
  int size = 1024;  // atlas width and height, texels (power of two, 64..8192)
  // Samples closer than this to the silhouette's rim are not used, pixels; the weight then
  // rises to full over `rimRampPx`.
  double rimMarginPx = 2.5;
  double rimRampPx = 2.5;
  // A surface point is seen when it is within this of the avatar's depth there, metres;
  // pixels within `occlusionRampPx` of a depth step weigh less.
  double visibilityTolerance_m = 0.02;
  double occlusionRampPx = 3.0;
  // Views seeing the surface at more than acos(minCos) from its normal are not used; a view's
  // weight is cos^cosPower of that angle (higher: narrower blends between views, less
  // ghosting where the surface is off by a little).
  double minCos = 0.15;
  double cosPower = 4.0;
  // A texel whose views weigh less than this in all (grazing, or near rims) leans towards the
  // surface colour around it (the vertices' colours, spread over the mesh to what no view saw).
  double minConfidence = 0.1;
  double despillBandPx = 4;  // band inside the rim that is despilled, pixels (0: none)
  // Estimate the lighting and store the albedo (see above); off: colours as seen.
  bool delight = true;
  // The fitted lighting is used when its residual is below this fraction of the flat one.
  double delightGain = 0.8;

  Status validate() const;
};

struct TextureView {
  const Camera* camera = nullptr;
  cv::Mat image;                       // CV_8UC3 BGR
  cv::Mat mask;                        // CV_8U person silhouette
  std::optional<cv::Vec3b> keyColour;  // for despill; none: estimated from the border
};

struct TextureReport {
  double seenFraction = 0;  // of the texels inside charts, the share some view saw
  CameraLighting lighting;  // what the atlas was de-lit with (estimated false: not)
  int lightingSamples = 0;  // surface points seen by two views or more, used for the fit
};

// The atlas of `mesh` (rest pose, with uvs / cornerUvs and normals) from the views.
cv::Mat bakeTexture(const TriMesh& mesh, const std::vector<TextureView>& views,
                    const TextureOptions& options = {}, TextureReport* report = nullptr);

// Fills the texels where `valid` (CV_8U) is 0 from their neighbours (pull-push), in place.
void pullPushFill(cv::Mat* bgr, const cv::Mat& valid);

}  // namespace modelcap
