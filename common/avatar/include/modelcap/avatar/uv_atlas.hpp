// The avatar's texture layout: one chart per body segment and box direction.
//
// The generic model's own atlas (front and back orthographic charts) squeezes the body's
// sides into slivers, where the side views' colour would be lost. The avatar gets its own
// layout instead: each triangle goes to the chart of its segment (the H-Anim segment most of
// its corners belong to) and of the box direction (+-x, +-y, +-z) nearest its normal, and is
// projected orthographically along that direction, so no triangle is seen at more than about
// 55 degrees from its chart and parts never overlap one another (a chart holds one segment).
// The charts are packed in shelves at one texel density for the whole body (the largest that
// fits), `padding` texels apart, so filtering never mixes two charts.
#pragma once

#include "modelcap/body/mesh.hpp"

namespace modelcap {

struct AtlasReport {
  int charts = 0;
  double texelsPerMetre = 0;
  double coverage = 0;  // of the atlas, the share inside charts' boxes
};

// Sets `mesh->cornerUvs` (and `uvs`, each vertex the UV of its first corner) from the layout.
// `size` is the atlas' side in texels.
AtlasReport makeSegmentBoxAtlas(TriMesh* mesh, int size, int padding = 4);

}  // namespace modelcap
