// Test and benchmark meshes.
#pragma once

#include "modelcap/render/render.hpp"

namespace modelcap {

// UV sphere: `rings` latitude bands x `segments` longitudes, 2*segments*(rings-1) triangles,
// UVs (u around, v from the north pole down), smooth normals, label 1.
RenderMesh makeUvSphere(const Eigen::Vector3f& centre, float radius, int rings, int segments);
// Axis-aligned box, 12 triangles, flat normals (24 vertices), each face labelled 1..6 in the
// order +X, -X, +Y, -Y, +Z, -Z, UVs 0..1 per face.
RenderMesh makeBox(const Eigen::Vector3f& minCorner, const Eigen::Vector3f& maxCorner);
// Appends `b` to `a` (indices shifted; textures appended, triangleTexture adjusted).
void appendMesh(RenderMesh& a, const RenderMesh& b);
// A checkerboard texture: `cells` x `cells` squares of `cellPx` pixels, two BGR colours.
cv::Mat makeChecker(int cells, int cellPx, cv::Vec3b a, cv::Vec3b b);

}  // namespace modelcap
