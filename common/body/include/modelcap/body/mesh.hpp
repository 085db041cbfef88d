// Triangle meshes of the body: the generic model, a subject's ground-truth surface, avatars.
//
// Conventions: metres, world +Y up, the figure faces +Z (as skeleton.hpp). Triangles are
// counter-clockwise seen from outside (normals point out). Every per-vertex array is either
// empty or has one entry per position.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "modelcap/body/kinematics.hpp"
#include "modelcap/body/se3.hpp"
#include "modelcap/body/skeleton.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

// Linear-blend skinning influences of one vertex: up to 4 skeleton joint indices (-1 = unused)
// with weights summing to 1 (unused slots weigh 0), sorted by decreasing weight.
struct SkinInfluence {
  std::array<int, 4> joint{{-1, -1, -1, -1}};
  std::array<float, 4> weight{{0.f, 0.f, 0.f, 0.f}};
};

struct TriMesh {
  std::vector<Eigen::Vector3d> positions;  // metres, world, rest pose
  std::vector<Eigen::Vector3i> triangles;  // vertex indices, counter-clockwise from outside
  std::vector<Eigen::Vector3d> normals;    // unit, per vertex (computeNormals)
  std::vector<Eigen::Vector2d> uvs;        // per vertex, one texture atlas in [0,1]^2, v down
  // Per triangle corner UVs (3 per triangle, same atlas): equal to `uvs` except on triangles
  // crossing an atlas seam, where all three corners use the triangle's own chart. Optional.
  std::vector<std::array<Eigen::Vector2d, 3>> cornerUvs;
  // Per vertex: index of the Skeleton joint that moves the vertex's H-Anim segment
  // (e.g. the l_elbow joint index for l_forearm vertices); never HumanoidRoot.
  std::vector<int> segment;
  std::vector<SkinInfluence> skin;  // per vertex LBS influences

  int numVertices() const { return static_cast<int>(positions.size()); }
  int numTriangles() const { return static_cast<int>(triangles.size()); }
};

// Area-weighted per-vertex normals (overwrites mesh->normals).
void computeNormals(TriMesh* mesh);

struct MeshTopology {
  int vertices = 0, triangles = 0, edges = 0;
  int boundaryEdges = 0;        // edges used by one triangle
  int nonManifoldEdges = 0;     // edges used by three or more triangles
  int inconsistentEdges = 0;    // edges traversed twice in the same direction (flipped faces)
  int degenerateTriangles = 0;  // repeated vertex index or zero area
  int components = 0;           // connected components (by shared vertices)
  int eulerCharacteristic = 0;  // V - E + F (2 for one closed sphere-like surface)
  // Closed and manifold: every edge shared by exactly two triangles, consistently oriented.
  bool closedManifold() const {
    return boundaryEdges == 0 && nonManifoldEdges == 0 && inconsistentEdges == 0 && triangles > 0;
  }
};
MeshTopology analyzeTopology(const TriMesh& mesh);

struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();
  Eigen::Vector3d size() const { return max - min; }
};
Aabb boundingBox(const TriMesh& mesh);

// Signed volume (m^3), positive for outward-oriented closed meshes.
double volume(const TriMesh& mesh);
// Generalized winding number of a closed mesh about `p` (about 1 inside, 0 outside).
double windingNumber(const TriMesh& mesh, const Eigen::Vector3d& p);
bool isInside(const TriMesh& mesh, const Eigen::Vector3d& p);
// Nearest ray-triangle hit at distance > 0 along unit `dir` from `origin`; returns the distance.
std::optional<double> raycast(const TriMesh& mesh, const Eigen::Vector3d& origin,
                              const Eigen::Vector3d& dir);

// Wavefront OBJ with v/vt/vn (corner UVs if present, else vertex UVs). When `texturePng` is
// given, also writes `<path without .obj>.mtl` referring to it (a file name next to the OBJ).
Status writeObj(const std::string& path, const TriMesh& mesh, const std::string& texturePng = "");
// Reads a Wavefront OBJ's geometry: `v` positions and `f` faces (v, v/vt, v//vn, v/vt/vn;
// negative indices count back; polygons are split into fans). Texture coordinates, normals,
// groups and materials are not read. Fails naming the file and line on anything malformed.
Result<TriMesh> readObj(const std::string& path);
// ASCII PLY with position, normal, uv (s,t) and segment label per vertex.
Status writePly(const std::string& path, const TriMesh& mesh);

// A copy whose vertices are duplicated along atlas seams so that per-vertex UVs equal the corner
// UVs (for renderers taking per-vertex UVs). Positions stay equal, so it is watertight in
// geometry but no longer closed by index; segment/skin/normals are copied.
TriMesh splitUvSeams(const TriMesh& mesh);
// The inverse: vertices at the same position (bit for bit, as splitUvSeams leaves them) become
// one (its first copy's attributes), each triangle corner keeps its UV in `cornerUvs`. A mesh
// cut along its atlas seams is closed by index again.
TriMesh weldUvSeams(const TriMesh& mesh);

// Linear-blend skinning: x = sum_i w_i * world_T_segment[j_i] * x_rest, normals likewise with
// the rotations. `world_T_segment` is FkResult::world_T_segment (rest world -> posed world) of
// the skeleton the mesh was built on. Returns the posed mesh (same topology, UVs, labels).
TriMesh skin(const TriMesh& rest, const std::vector<SE3>& world_T_segment);
TriMesh skin(const TriMesh& rest, const KinematicModel& model, const Pose& pose);
// The skinned positions alone, as floats (a renderer's vertices), without copying the mesh.
void skinPositions(const TriMesh& rest, const std::vector<SE3>& world_T_segment,
                   std::vector<Eigen::Vector3f>* out);

// Validity of the per-vertex attributes: sizes, finite values, labels in [1, skeleton size),
// weights >= 0 summing to 1 within 1e-4 with valid joints, UVs in [0,1]. Returns the first problem.
Status validateAttributes(const TriMesh& mesh, const Skeleton& skeleton);

}  // namespace modelcap
