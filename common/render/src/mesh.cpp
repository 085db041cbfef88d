#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "modelcap/core/strings.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/render/shapes.hpp"

namespace modelcap {

Status RenderMesh::validate() const {
  const size_t nv = positions.size(), nt = triangles.size();
  for (size_t i = 0; i < nv; ++i) {
    if (!positions[i].allFinite())
      return invalidArgument(str("mesh: positions[", i, "] not finite"));
  }
  for (size_t i = 0; i < nt; ++i) {
    for (int k = 0; k < 3; ++k) {
      const int v = triangles[i][k];
      if (v < 0 || static_cast<size_t>(v) >= nv) {
        return invalidArgument(
            str("mesh: triangles[", i, "] index ", v, " out of range (", nv, " vertices)"));
      }
    }
  }
  auto sized = [&](size_t n, size_t want, const char* what) -> Status {
    if (n != 0 && n != want) {
      return invalidArgument(str("mesh: ", what, " has ", n, " entries, expected ", want));
    }
    return Status::ok();
  };
  MC_RETURN_IF_ERROR(sized(normals.size(), nv, "normals"));
  MC_RETURN_IF_ERROR(sized(uvs.size(), nv, "uvs"));
  MC_RETURN_IF_ERROR(sized(vertexColours.size(), nv, "vertexColours"));
  MC_RETURN_IF_ERROR(sized(vertexLabels.size(), nv, "vertexLabels"));
  MC_RETURN_IF_ERROR(sized(triangleLabels.size(), nt, "triangleLabels"));
  MC_RETURN_IF_ERROR(sized(triangleTexture.size(), nt, "triangleTexture"));
  for (size_t i = 0; i < textures.size(); ++i) {
    if (textures[i].type() != CV_8UC3 || textures[i].empty()) {
      return invalidArgument(str("mesh: textures[", i, "] is not a non-empty CV_8UC3 image"));
    }
  }
  for (size_t i = 0; i < triangleTexture.size(); ++i) {
    const int t = triangleTexture[i];
    if (t < -1 || t >= static_cast<int>(textures.size())) {
      return invalidArgument(str("mesh: triangleTexture[", i, "] = ", t, " out of range"));
    }
    if (t >= 0 && uvs.empty()) return invalidArgument("mesh: textured triangles need uvs");
  }
  return Status::ok();
}

std::vector<Eigen::Vector3f> computeVertexNormals(const RenderMesh& mesh) {
  std::vector<Eigen::Vector3f> n(mesh.positions.size(), Eigen::Vector3f::Zero());
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f& a = mesh.positions[static_cast<size_t>(t[0])];
    const Eigen::Vector3f& b = mesh.positions[static_cast<size_t>(t[1])];
    const Eigen::Vector3f& c = mesh.positions[static_cast<size_t>(t[2])];
    const Eigen::Vector3f fn = (b - a).cross(c - a);  // length = 2 * area
    for (int k = 0; k < 3; ++k) n[static_cast<size_t>(t[k])] += fn;
  }
  for (auto& v : n) {
    const float len = v.norm();
    if (len > 0.0f) v /= len;
  }
  return n;
}

RenderMesh makeUvSphere(const Eigen::Vector3f& centre, float radius, int rings, int segments) {
  MC_CHECK(rings >= 2 && segments >= 3, "makeUvSphere: too few rings or segments");
  RenderMesh m;
  // Vertices: (rings + 1) rows x (segments + 1) columns (the seam column is duplicated for UVs).
  for (int r = 0; r <= rings; ++r) {
    const double theta = std::numbers::pi * r / rings;  // from +Y (north) down
    for (int s = 0; s <= segments; ++s) {
      const double phi = 2.0 * std::numbers::pi * s / segments;
      const Eigen::Vector3f dir(static_cast<float>(std::sin(theta) * std::sin(phi)),
                                static_cast<float>(std::cos(theta)),
                                static_cast<float>(std::sin(theta) * std::cos(phi)));
      m.positions.push_back(centre + radius * dir);
      m.normals.push_back(dir);
      m.uvs.emplace_back(static_cast<float>(s) / segments, static_cast<float>(r) / rings);
    }
  }
  const int cols = segments + 1;
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = r * cols + s, b = a + 1, c = a + cols, d = c + 1;
      // Outward counter-clockwise: going down (c) then around (+phi turns from +Z to +X).
      if (r != 0) m.triangles.emplace_back(a, c, b);
      if (r != rings - 1) m.triangles.emplace_back(b, c, d);
    }
  }
  m.triangleLabels.assign(m.triangles.size(), 1);
  return m;
}

RenderMesh makeBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  RenderMesh m;
  // Each face: normal axis, sign; corners listed counter-clockwise seen from outside.
  for (int face = 0; face < 6; ++face) {
    const int axis = face / 2;
    const float sign = face % 2 == 0 ? 1.0f : -1.0f;
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    Eigen::Vector3f n = Eigen::Vector3f::Zero();
    n[axis] = sign;
    const int base = static_cast<int>(m.positions.size());
    const float fixed = sign > 0 ? hi[axis] : lo[axis];
    const float us[4] = {0, 1, 1, 0}, vs[4] = {0, 0, 1, 1};
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector3f p;
      p[axis] = fixed;
      p[u] = us[k] > 0 ? hi[u] : lo[u];
      p[v] = vs[k] > 0 ? hi[v] : lo[v];
      m.positions.push_back(p);
      m.normals.push_back(n);
      m.uvs.emplace_back(us[k], 1.0f - vs[k]);
    }
    // (u, v, n) is right-handed, so 0-1-2 is counter-clockwise seen from +n.
    if (sign > 0) {
      m.triangles.emplace_back(base, base + 1, base + 2);
      m.triangles.emplace_back(base, base + 2, base + 3);
    } else {
      m.triangles.emplace_back(base, base + 2, base + 1);
      m.triangles.emplace_back(base, base + 3, base + 2);
    }
    m.triangleLabels.push_back(static_cast<uint8_t>(face + 1));
    m.triangleLabels.push_back(static_cast<uint8_t>(face + 1));
  }
  return m;
}

void appendMesh(RenderMesh& a, const RenderMesh& b) {
  const int offset = static_cast<int>(a.positions.size());
  const size_t na = a.positions.size(), ta = a.triangles.size();
  auto fill = [](auto& dst, const auto& src, size_t nOld, size_t nNew, auto def) {
    if (dst.empty() && src.empty()) return;
    if (dst.empty()) dst.assign(nOld, def);
    if (src.empty())
      dst.resize(nOld + nNew, def);
    else
      dst.insert(dst.end(), src.begin(), src.end());
  };
  const size_t nb = b.positions.size(), tb = b.triangles.size();
  // Normals: compute for a side that has none, so both keep their shading.
  if (!a.normals.empty() || !b.normals.empty()) {
    if (a.normals.empty()) a.normals = computeVertexNormals(a);
    std::vector<Eigen::Vector3f> bn = b.normals.empty() ? computeVertexNormals(b) : b.normals;
    a.normals.insert(a.normals.end(), bn.begin(), bn.end());
  }
  fill(a.uvs, b.uvs, na, nb, Eigen::Vector2f(0, 0));
  fill(a.vertexColours, b.vertexColours, na, nb, cv::Vec3b(170, 170, 170));
  fill(a.vertexLabels, b.vertexLabels, na, nb, uint8_t{1});
  // Triangle textures: make both explicit when either has textures.
  const int16_t texOffset = static_cast<int16_t>(a.textures.size());
  if (!a.textures.empty() || !b.textures.empty()) {
    if (a.triangleTexture.empty()) {
      a.triangleTexture.assign(ta,
                               static_cast<int16_t>(a.textures.empty() || a.uvs.empty() ? -1 : 0));
    }
    for (size_t i = 0; i < tb; ++i) {
      int16_t t =
          b.triangleTexture.empty() ? int16_t(b.textures.empty() ? -1 : 0) : b.triangleTexture[i];
      a.triangleTexture.push_back(t < 0 ? int16_t(-1) : int16_t(t + texOffset));
    }
  }
  a.textures.insert(a.textures.end(), b.textures.begin(), b.textures.end());
  fill(a.triangleLabels, b.triangleLabels, ta, tb, uint8_t{1});
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  for (const auto& t : b.triangles) a.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
}

cv::Mat makeChecker(int cells, int cellPx, cv::Vec3b a, cv::Vec3b b) {
  cv::Mat img(cells * cellPx, cells * cellPx, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      img.at<cv::Vec3b>(y, x) = ((x / cellPx + y / cellPx) % 2 == 0) ? a : b;
  return img;
}

}  // namespace modelcap
