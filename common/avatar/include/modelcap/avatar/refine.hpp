// Silhouette refinement (beyond the paper): the deformed mesh's vertices move along their
// normals until its projections agree with the person's silhouette in every given view
// (4 or more: a calibrated ring of 8 constrains more of the shape than the paper's 4).
//
// Each iteration renders the mesh in every view. A vertex on the rim of a view's projection
// (its normal nearly orthogonal to the view ray, on the boundary of the rendered mask, not
// hidden) should lie on the person's rim: the signed distance of its pixel to the person's
// silhouette, minus its distance to the mesh's own, converted to metres at its depth and
// divided by how much of its normal shows in the image, is how far it should move along its
// normal. The offsets of all views are averaged per vertex and spread to the vertices no rim
// constrains by a smooth (Laplacian) field over the mesh, so the surface moves as a whole and
// keeps its shape between the rims; a step is at most `maxStep_m`. The mesh's topology never
// changes.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "modelcap/body/mesh.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

struct RefineOptions {
  int iterations = 5;
  // Rim vertices: |normal . ray| below this, and within `rimBandPx` of the rendered mask's
  // boundary.
  double rimCos = 0.35;
  double rimBandPx = 1.5;
  double maxStep_m = 0.02;        // per iteration
  double smoothness = 2.0;        // weight of the offset field's edge smoothness
  double minNormalInImage = 0.3;  // vertices whose normal barely shows in the image do not vote
  int solverIterations = 300;

  Status validate() const;
};

struct RefineView {
  const Camera* camera = nullptr;
  cv::Mat mask;  // CV_8U person silhouette
};

struct RefineReport {
  int iterations = 0;
  std::vector<double> meanAbsOffsetPx;  // per iteration: mean |offset| of the rim vertices
  std::vector<int> rimVertices;         // per iteration
};

// Moves `mesh`'s positions (normals recomputed) towards the silhouettes. No triangle turns
// over from its orientation in `reference` (same topology; default: the mesh as given).
void refineToSilhouettes(TriMesh* mesh, const std::vector<RefineView>& views,
                         const RefineOptions& options = {}, RefineReport* report = nullptr,
                         const TriMesh* reference = nullptr);

// The mesh's vertex adjacency (each vertex's neighbours, sorted, no duplicates).
std::vector<std::vector<int>> vertexNeighbours(const TriMesh& mesh);

}  // namespace modelcap
