#include "modelcap/avatar/uv_atlas.hpp"

#include <algorithm>
#include <cmath>
#include <map>

namespace modelcap {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// Image-like axes (u right, v down) of a chart seen from box direction d (0..5: +x, -x, +y,
// -y, +z, -z), looking at the surface from outside.
Vector2d project(int d, const Vector3d& p) {
  switch (d) {
    case 0:
      return {-p.z(), -p.y()};  // seen from +x (the left side): front (+z) on the image left
    case 1:
      return {p.z(), -p.y()};
    case 2:
      return {p.x(), p.z()};  // from above: front at the bottom
    case 3:
      return {p.x(), -p.z()};
    case 4:
      return {p.x(), -p.y()};  // the front view
    default:
      return {-p.x(), -p.y()};
  }
}

int boxDirection(const Vector3d& n) {
  const Vector3d a = n.cwiseAbs();
  if (a.x() >= a.y() && a.x() >= a.z()) return n.x() >= 0 ? 0 : 1;
  if (a.y() >= a.z()) return n.y() >= 0 ? 2 : 3;
  return n.z() >= 0 ? 4 : 5;
}

struct Chart {
  std::vector<int> triangles;
  Vector2d lo = Vector2d::Constant(1e300), hi = Vector2d::Constant(-1e300);
  Vector2d offset = Vector2d::Zero();  // texels: where lo lands
};

// Shelf packing of the charts' boxes at density k; false when they do not fit.
bool pack(std::vector<Chart*>& charts, double k, int size, int padding) {
  double x = padding, y = padding, shelf = 0;
  for (Chart* c : charts) {
    const double w = (c->hi.x() - c->lo.x()) * k, h = (c->hi.y() - c->lo.y()) * k;
    if (w + 2 * padding > size || h + 2 * padding > size) return false;
    if (x + w + padding > size) {
      x = padding;
      y += shelf + padding;
      shelf = 0;
    }
    if (y + h + padding > size) return false;
    c->offset = Vector2d(std::floor(x), std::floor(y));
    x = std::floor(x) + std::ceil(w) + padding;
    shelf = std::max(shelf, std::ceil(h));
  }
  return true;
}

}  // namespace

AtlasReport makeSegmentBoxAtlas(TriMesh* mesh, int size, int padding) {
  AtlasReport report;
  std::map<std::pair<int, int>, Chart> charts;  // (segment, direction)
  const auto& P = mesh->positions;
  for (size_t t = 0; t < mesh->triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh->triangles[t];
    const int s0 = mesh->segment[static_cast<size_t>(tri[0])];
    const int s1 = mesh->segment[static_cast<size_t>(tri[1])];
    const int s2 = mesh->segment[static_cast<size_t>(tri[2])];
    const int seg = (s1 == s2) ? s1 : s0;
    const Vector3d n = (P[static_cast<size_t>(tri[1])] - P[static_cast<size_t>(tri[0])])
                           .cross(P[static_cast<size_t>(tri[2])] - P[static_cast<size_t>(tri[0])]);
    const int d = boxDirection(n);
    Chart& c = charts[{seg, d}];
    c.triangles.push_back(static_cast<int>(t));
    for (int k = 0; k < 3; ++k) {
      const Vector2d q = project(d, P[static_cast<size_t>(tri[k])]);
      c.lo = c.lo.cwiseMin(q);
      c.hi = c.hi.cwiseMax(q);
    }
  }
  std::vector<Chart*> order;
  double area = 0;
  for (auto& [key, c] : charts) {
    order.push_back(&c);
    area += (c.hi - c.lo).prod();
  }
  // Tallest first (shelves waste least), then by key order for ties: deterministic.
  std::stable_sort(order.begin(), order.end(), [](const Chart* a, const Chart* b) {
    return (a->hi.y() - a->lo.y()) > (b->hi.y() - b->lo.y());
  });
  // The largest density that packs: start from the area bound and shrink by 2 % steps.
  double k = std::sqrt(static_cast<double>(size) * size / std::max(area, 1e-9));
  while (!pack(order, k, size, padding) && k > 1e-3) k *= 0.98;
  mesh->cornerUvs.assign(mesh->triangles.size(), {});
  mesh->uvs.assign(mesh->positions.size(), Vector2d::Zero());
  std::vector<uint8_t> set(mesh->positions.size(), 0);
  for (auto& [key, c] : charts) {
    const int d = key.second;
    for (int t : c.triangles) {
      const Eigen::Vector3i& tri = mesh->triangles[static_cast<size_t>(t)];
      for (int j = 0; j < 3; ++j) {
        const Vector2d q = project(d, P[static_cast<size_t>(tri[j])]);
        Vector2d uv = ((q - c.lo) * k + c.offset) / size;
        uv = uv.cwiseMax(0.0).cwiseMin(1.0);
        mesh->cornerUvs[static_cast<size_t>(t)][static_cast<size_t>(j)] = uv;
        if (!set[static_cast<size_t>(tri[j])]) {
          mesh->uvs[static_cast<size_t>(tri[j])] = uv;
          set[static_cast<size_t>(tri[j])] = 1;
        }
      }
    }
  }
  report.charts = static_cast<int>(charts.size());
  report.texelsPerMetre = k;
  report.coverage = area * k * k / (static_cast<double>(size) * size);
  return report;
}

}  // namespace modelcap
