#include "modelcap/body/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

void computeNormals(TriMesh* mesh) {
  mesh->normals.assign(mesh->positions.size(), Eigen::Vector3d::Zero());
  for (const auto& t : mesh->triangles) {
    const Eigen::Vector3d& a = mesh->positions[static_cast<size_t>(t[0])];
    const Eigen::Vector3d& b = mesh->positions[static_cast<size_t>(t[1])];
    const Eigen::Vector3d& c = mesh->positions[static_cast<size_t>(t[2])];
    const Eigen::Vector3d n = (b - a).cross(c - a);  // |n| = 2 * area: area weighting
    for (int k = 0; k < 3; ++k) mesh->normals[static_cast<size_t>(t[k])] += n;
  }
  for (auto& n : mesh->normals) {
    const double len = n.norm();
    n = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::UnitY();
  }
}

MeshTopology analyzeTopology(const TriMesh& mesh) {
  MeshTopology r;
  r.vertices = mesh.numVertices();
  r.triangles = mesh.numTriangles();
  const uint64_t n = static_cast<uint64_t>(mesh.positions.size());
  // key = (min, max) vertex pair; value = (uses, forward uses)
  std::unordered_map<uint64_t, std::pair<int, int>> edges;
  edges.reserve(mesh.triangles.size() * 2);
  std::vector<int> parent(mesh.positions.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[static_cast<size_t>(x)] != x) {
      parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
      x = parent[static_cast<size_t>(x)];
    }
    return x;
  };
  for (const auto& t : mesh.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2])
      ++r.degenerateTriangles;
    else {
      const auto& a = mesh.positions[static_cast<size_t>(t[0])];
      const auto& b = mesh.positions[static_cast<size_t>(t[1])];
      const auto& c = mesh.positions[static_cast<size_t>(t[2])];
      if ((b - a).cross(c - a).norm() <= 0.0) ++r.degenerateTriangles;
    }
    for (int k = 0; k < 3; ++k) {
      const uint64_t a = static_cast<uint64_t>(t[k]), b = static_cast<uint64_t>(t[(k + 1) % 3]);
      auto& e = edges[std::min(a, b) * n + std::max(a, b)];
      ++e.first;
      if (a < b) ++e.second;
      const int ra = find(t[k]), rb = find(t[(k + 1) % 3]);
      if (ra != rb) parent[static_cast<size_t>(ra)] = rb;
    }
  }
  r.edges = static_cast<int>(edges.size());
  for (const auto& [key, e] : edges) {
    (void)key;
    if (e.first == 1)
      ++r.boundaryEdges;
    else if (e.first > 2)
      ++r.nonManifoldEdges;
    else if (e.second != 1)
      ++r.inconsistentEdges;
  }
  std::vector<char> used(mesh.positions.size(), 0);
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) used[static_cast<size_t>(t[k])] = 1;
  for (size_t i = 0; i < used.size(); ++i)
    if (used[i] && find(static_cast<int>(i)) == static_cast<int>(i)) ++r.components;
  r.eulerCharacteristic = r.vertices - r.edges + r.triangles;
  return r;
}

Aabb boundingBox(const TriMesh& mesh) {
  Aabb b;
  if (mesh.positions.empty()) return b;
  b.min = b.max = mesh.positions[0];
  for (const auto& p : mesh.positions) {
    b.min = b.min.cwiseMin(p);
    b.max = b.max.cwiseMax(p);
  }
  return b;
}

double volume(const TriMesh& mesh) {
  double v = 0;
  for (const auto& t : mesh.triangles)
    v += mesh.positions[static_cast<size_t>(t[0])].dot(
        mesh.positions[static_cast<size_t>(t[1])].cross(mesh.positions[static_cast<size_t>(t[2])]));
  return v / 6.0;
}

double windingNumber(const TriMesh& mesh, const Eigen::Vector3d& p) {
  // Van Oosterom & Strackee solid angle of every triangle, summed, over 4 pi.
  double total = 0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions[static_cast<size_t>(t[0])] - p;
    const Eigen::Vector3d b = mesh.positions[static_cast<size_t>(t[1])] - p;
    const Eigen::Vector3d c = mesh.positions[static_cast<size_t>(t[2])] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2.0 * std::atan2(num, den);
  }
  return total / (4.0 * M_PI);
}

bool isInside(const TriMesh& mesh, const Eigen::Vector3d& p) {
  return windingNumber(mesh, p) > 0.5;
}

std::optional<double> raycast(const TriMesh& mesh, const Eigen::Vector3d& origin,
                              const Eigen::Vector3d& dir) {
  std::optional<double> best;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.positions[static_cast<size_t>(t[0])];
    const Eigen::Vector3d e1 = mesh.positions[static_cast<size_t>(t[1])] - a;
    const Eigen::Vector3d e2 = mesh.positions[static_cast<size_t>(t[2])] - a;
    const Eigen::Vector3d pv = dir.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-18) continue;
    const double inv = 1.0 / det;
    const Eigen::Vector3d tv = origin - a;
    const double u = tv.dot(pv) * inv;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = dir.dot(qv) * inv;
    if (v < 0 || u + v > 1) continue;
    const double d = e2.dot(qv) * inv;
    if (d > 1e-12 && (!best || d < *best)) best = d;
  }
  return best;
}

namespace {
Eigen::Vector2d cornerUv(const TriMesh& m, size_t tri, int k) {
  if (!m.cornerUvs.empty()) return m.cornerUvs[tri][static_cast<size_t>(k)];
  if (!m.uvs.empty()) return m.uvs[static_cast<size_t>(m.triangles[tri][k])];
  return Eigen::Vector2d::Zero();
}
}  // namespace

Status writeObj(const std::string& path, const TriMesh& mesh, const std::string& texturePng) {
  std::ostringstream out;
  out.precision(7);
  out << "# modelcap body mesh: metres, +Y up, facing +Z\n";
  const bool hasUv = !mesh.cornerUvs.empty() || !mesh.uvs.empty();
  if (!texturePng.empty()) {
    std::string mtl = path;
    if (mtl.size() > 4 && mtl.substr(mtl.size() - 4) == ".obj") mtl.resize(mtl.size() - 4);
    mtl += ".mtl";
    MC_RETURN_IF_ERROR(writeFileAtomic(
        mtl, str("newmtl body\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd ", texturePng, "\n")));
    const auto slash = mtl.find_last_of('/');
    out << "mtllib " << (slash == std::string::npos ? mtl : mtl.substr(slash + 1))
        << "\nusemtl body\n";
  }
  for (const auto& p : mesh.positions) out << "v " << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  for (const auto& n : mesh.normals) out << "vn " << n.x() << ' ' << n.y() << ' ' << n.z() << '\n';
  if (hasUv) {
    // OBJ's vt has v up; our atlas has v down (image rows).
    if (!mesh.cornerUvs.empty()) {
      for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector2d uv = cornerUv(mesh, t, k);
          out << "vt " << uv.x() << ' ' << 1.0 - uv.y() << '\n';
        }
      }
    } else {
      for (const auto& uv : mesh.uvs) out << "vt " << uv.x() << ' ' << 1.0 - uv.y() << '\n';
    }
  }
  const bool hasN = !mesh.normals.empty();
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    out << 'f';
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[t][k] + 1;
      out << ' ' << v;
      if (hasUv || hasN) {
        out << '/';
        if (hasUv) out << (mesh.cornerUvs.empty() ? v : static_cast<int>(3 * t) + k + 1);
        if (hasN) out << '/' << v;
      }
    }
    out << '\n';
  }
  return writeFileAtomic(path, out.str());
}

Result<TriMesh> readObj(const std::string& path) {
  std::ifstream in(path);
  if (!in) return notFound(str(path, ": cannot open"));
  TriMesh mesh;
  std::string line;
  int lineNo = 0;
  std::vector<int> face;
  while (std::getline(in, line)) {
    ++lineNo;
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag) || tag[0] == '#') continue;
    if (tag == "v") {
      Eigen::Vector3d p;
      if (!(ls >> p.x() >> p.y() >> p.z()) || !p.allFinite()) {
        return invalidArgument(str(path, ":", lineNo, ": a vertex needs three finite numbers"));
      }
      mesh.positions.push_back(p);
    } else if (tag == "f") {
      face.clear();
      std::string corner;
      while (ls >> corner) {
        const auto slash = corner.find('/');
        const auto idx = parseInt(corner.substr(0, slash));
        const int n = static_cast<int>(mesh.positions.size());
        if (!idx || *idx == 0) {
          return invalidArgument(str(path, ":", lineNo, ": bad face corner '", corner, "'"));
        }
        const int64_t v = *idx > 0 ? *idx - 1 : n + *idx;
        if (v < 0 || v >= n) {
          return invalidArgument(
              str(path, ":", lineNo, ": face refers to vertex ", *idx, " of ", n));
        }
        face.push_back(static_cast<int>(v));
      }
      if (face.size() < 3)
        return invalidArgument(str(path, ":", lineNo, ": a face needs 3 corners"));
      for (size_t k = 1; k + 1 < face.size(); ++k) {
        mesh.triangles.emplace_back(face[0], face[k], face[k + 1]);
      }
    }
  }
  if (mesh.triangles.empty()) return invalidArgument(str(path, ": no faces"));
  return mesh;
}

Status writePly(const std::string& path, const TriMesh& mesh) {
  std::ofstream out(path);
  if (!out) return invalidArgument(str("cannot write ", path));
  out.precision(7);
  const bool hasN = mesh.normals.size() == mesh.positions.size();
  const bool hasUv = mesh.uvs.size() == mesh.positions.size();
  const bool hasSeg = mesh.segment.size() == mesh.positions.size();
  out << "ply\nformat ascii 1.0\ncomment modelcap body mesh: metres, +Y up, facing +Z\n"
      << "element vertex " << mesh.positions.size()
      << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (hasN) out << "property float nx\nproperty float ny\nproperty float nz\n";
  if (hasUv) out << "property float s\nproperty float t\n";
  if (hasSeg) out << "property int segment\n";
  out << "element face " << mesh.triangles.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const auto& p = mesh.positions[i];
    out << p.x() << ' ' << p.y() << ' ' << p.z();
    if (hasN)
      out << ' ' << mesh.normals[i].x() << ' ' << mesh.normals[i].y() << ' ' << mesh.normals[i].z();
    if (hasUv) out << ' ' << mesh.uvs[i].x() << ' ' << 1.0 - mesh.uvs[i].y();
    if (hasSeg) out << ' ' << mesh.segment[i];
    out << '\n';
  }
  for (const auto& t : mesh.triangles) out << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  if (!out) return invalidArgument(str("write failed: ", path));
  return Status::ok();
}

TriMesh weldUvSeams(const TriMesh& mesh) {
  TriMesh out;
  std::map<std::array<double, 3>, int> first;
  std::vector<int> to(mesh.positions.size());
  const bool hasUv = mesh.uvs.size() == mesh.positions.size();
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const Eigen::Vector3d& p = mesh.positions[i];
    const auto [it, isNew] =
        first.emplace(std::array<double, 3>{p.x(), p.y(), p.z()}, out.numVertices());
    to[i] = it->second;
    if (!isNew) continue;
    out.positions.push_back(p);
    if (hasUv) out.uvs.push_back(mesh.uvs[i]);
    if (mesh.normals.size() == mesh.positions.size()) out.normals.push_back(mesh.normals[i]);
    if (mesh.segment.size() == mesh.positions.size()) out.segment.push_back(mesh.segment[i]);
    if (mesh.skin.size() == mesh.positions.size()) out.skin.push_back(mesh.skin[i]);
  }
  out.triangles.reserve(mesh.triangles.size());
  if (hasUv || !mesh.cornerUvs.empty()) out.cornerUvs.reserve(mesh.triangles.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    out.triangles.emplace_back(to[static_cast<size_t>(tri[0])], to[static_cast<size_t>(tri[1])],
                               to[static_cast<size_t>(tri[2])]);
    if (mesh.cornerUvs.size() == mesh.triangles.size()) {
      out.cornerUvs.push_back(mesh.cornerUvs[t]);
    } else if (hasUv) {
      out.cornerUvs.push_back({mesh.uvs[static_cast<size_t>(tri[0])],
                               mesh.uvs[static_cast<size_t>(tri[1])],
                               mesh.uvs[static_cast<size_t>(tri[2])]});
    }
  }
  return out;
}

TriMesh splitUvSeams(const TriMesh& mesh) {
  TriMesh out = mesh;
  if (mesh.cornerUvs.empty() || mesh.uvs.size() != mesh.positions.size()) return out;
  out.cornerUvs.clear();
  std::map<std::pair<int, std::pair<double, double>>, int> dup;
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[t][k];
      const Eigen::Vector2d& uv = mesh.cornerUvs[t][static_cast<size_t>(k)];
      if ((uv - mesh.uvs[static_cast<size_t>(v)]).squaredNorm() < 1e-20) continue;
      const auto key = std::make_pair(v, std::make_pair(uv.x(), uv.y()));
      auto it = dup.find(key);
      if (it == dup.end()) {
        const int nv = out.numVertices();
        out.positions.push_back(mesh.positions[static_cast<size_t>(v)]);
        out.uvs.push_back(uv);
        if (!mesh.normals.empty()) out.normals.push_back(mesh.normals[static_cast<size_t>(v)]);
        if (!mesh.segment.empty()) out.segment.push_back(mesh.segment[static_cast<size_t>(v)]);
        if (!mesh.skin.empty()) out.skin.push_back(mesh.skin[static_cast<size_t>(v)]);
        it = dup.emplace(key, nv).first;
      }
      out.triangles[t][k] = it->second;
    }
  return out;
}

namespace {

// The blended transform of one vertex's influences; false when it has none.
bool blendInfluences(const SkinInfluence& s, const std::vector<SE3>& world_T_segment,
                     Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  R->setZero();
  t->setZero();
  double sum = 0;  // float weights sum to 1 only to ~1e-7: renormalise in double
  for (int k = 0; k < 4; ++k)
    if (s.joint[static_cast<size_t>(k)] >= 0) sum += s.weight[static_cast<size_t>(k)];
  if (sum <= 0) return false;
  for (int k = 0; k < 4; ++k) {
    if (s.joint[static_cast<size_t>(k)] < 0) continue;
    const double w = s.weight[static_cast<size_t>(k)] / sum;
    const SE3& g = world_T_segment.at(static_cast<size_t>(s.joint[static_cast<size_t>(k)]));
    *R += w * g.R;
    *t += w * g.t;
  }
  return true;
}

}  // namespace

TriMesh skin(const TriMesh& rest, const std::vector<SE3>& world_T_segment) {
  TriMesh out = rest;
  const bool hasN = rest.normals.size() == rest.positions.size();
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  for (size_t i = 0; i < rest.positions.size(); ++i) {
    if (!blendInfluences(rest.skin[i], world_T_segment, &R, &t)) continue;
    out.positions[i] = R * rest.positions[i] + t;
    if (hasN) {
      const Eigen::Vector3d n = R * rest.normals[i];
      const double len = n.norm();
      out.normals[i] = len > 0 ? Eigen::Vector3d(n / len) : rest.normals[i];
    }
  }
  return out;
}

void skinPositions(const TriMesh& rest, const std::vector<SE3>& world_T_segment,
                   std::vector<Eigen::Vector3f>* out) {
  out->resize(rest.positions.size());
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  for (size_t i = 0; i < rest.positions.size(); ++i) {
    (*out)[i] = blendInfluences(rest.skin[i], world_T_segment, &R, &t)
                    ? Eigen::Vector3d(R * rest.positions[i] + t).cast<float>()
                    : rest.positions[i].cast<float>();
  }
}

TriMesh skin(const TriMesh& rest, const KinematicModel& model, const Pose& pose) {
  FkResult fk;
  forwardKinematics(model, pose, &fk, false);
  return skin(rest, fk.world_T_segment);
}

Status validateAttributes(const TriMesh& mesh, const Skeleton& skeleton) {
  const size_t n = mesh.positions.size();
  if (mesh.normals.size() != n || mesh.uvs.size() != n || mesh.segment.size() != n ||
      mesh.skin.size() != n)
    return invalidArgument("per-vertex array sizes differ from the vertex count");
  if (!mesh.cornerUvs.empty() && mesh.cornerUvs.size() != mesh.triangles.size())
    return invalidArgument("corner UV count differs from the triangle count");
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k)
      if (t[k] < 0 || static_cast<size_t>(t[k]) >= n)
        return invalidArgument("triangle index out of range");
  auto uvOk = [](const Eigen::Vector2d& uv) {
    return std::isfinite(uv.x()) && std::isfinite(uv.y()) && uv.x() >= 0 && uv.x() <= 1 &&
           uv.y() >= 0 && uv.y() <= 1;
  };
  for (size_t i = 0; i < n; ++i) {
    if (!mesh.positions[i].allFinite())
      return invalidArgument(str("vertex ", i, ": position not finite"));
    if (!uvOk(mesh.uvs[i])) return invalidArgument(str("vertex ", i, ": uv outside [0,1]"));
    if (mesh.segment[i] < 1 || mesh.segment[i] >= skeleton.size())
      return invalidArgument(
          str("vertex ", i, ": segment label ", mesh.segment[i], " out of range"));
    double sum = 0;
    for (int k = 0; k < 4; ++k) {
      const int j = mesh.skin[i].joint[static_cast<size_t>(k)];
      const float w = mesh.skin[i].weight[static_cast<size_t>(k)];
      if (!(w >= 0.f)) return invalidArgument(str("vertex ", i, ": negative weight"));
      if (j < 0 && w != 0.f) return invalidArgument(str("vertex ", i, ": weight without a joint"));
      if (j >= skeleton.size()) return invalidArgument(str("vertex ", i, ": joint out of range"));
      sum += w;
    }
    if (std::abs(sum - 1.0) > 1e-4)
      return invalidArgument(str("vertex ", i, ": weights sum to ", sum));
  }
  for (const auto& c : mesh.cornerUvs)
    for (const auto& uv : c)
      if (!uvOk(uv)) return invalidArgument("corner uv outside [0,1]");
  return Status::ok();
}

}  // namespace modelcap
