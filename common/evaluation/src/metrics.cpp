#include "modelcap/evaluation/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "modelcap/core/status.hpp"

namespace modelcap {

double maskIou(const cv::Mat& a, const cv::Mat& b) {
  MC_CHECK(a.size() == b.size(), "maskIou: masks of different sizes");
  cv::Mat i, u;
  cv::bitwise_and(a != 0, b != 0, i);
  cv::bitwise_or(a != 0, b != 0, u);
  const int nu = cv::countNonZero(u);
  return nu == 0 ? 1.0 : static_cast<double>(cv::countNonZero(i)) / nu;
}

cv::Mat maskBoundary(const cv::Mat& mask) {
  const cv::Mat m = mask != 0;
  cv::Mat er;
  cv::erode(m, er, cv::getStructuringElement(cv::MORPH_CROSS, {3, 3}), {-1, -1}, 1,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  return m - er;
}

BoundaryError boundaryError(const cv::Mat& estimate, const cv::Mat& truth) {
  MC_CHECK(estimate.size() == truth.size(), "boundaryError: masks of different sizes");
  BoundaryError e;
  const cv::Mat be = maskBoundary(estimate), bt = maskBoundary(truth);
  const int ne = cv::countNonZero(be), nt = cv::countNonZero(bt);
  if (ne == 0 && nt == 0) return e;
  if (ne == 0 || nt == 0) {
    e.mean = e.max = std::hypot(estimate.cols, estimate.rows);
    return e;
  }
  double sum = 0;
  int n = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const cv::Mat& from = pass == 0 ? be : bt;
    const cv::Mat& to = pass == 0 ? bt : be;
    cv::Mat dist;
    cv::distanceTransform(255 - to, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    for (int y = 0; y < from.rows; ++y) {
      const uint8_t* f = from.ptr<uint8_t>(y);
      const float* d = dist.ptr<float>(y);
      for (int x = 0; x < from.cols; ++x) {
        if (!f[x]) continue;
        sum += d[x];
        ++n;
        e.max = std::max(e.max, static_cast<double>(d[x]));
      }
    }
  }
  e.mean = sum / n;
  return e;
}

int LabelCounts::pixels() const {
  int n = 0;
  for (int t : truth) n += t;
  return n;
}

double LabelCounts::accuracy() const {
  int h = 0;
  for (int k : hit) h += k;
  const int n = pixels();
  return n ? static_cast<double>(h) / n : 1.0;
}

LabelCounts countLabels(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& where) {
  MC_CHECK(estimate.size() == truth.size() && truth.size() == where.size() &&
               estimate.type() == CV_8U && truth.type() == CV_8U && where.type() == CV_8U,
           "countLabels: needs three CV_8U images of one size");
  LabelCounts c;
  for (int y = 0; y < where.rows; ++y) {
    const uint8_t* w = where.ptr<uint8_t>(y);
    const uint8_t* a = estimate.ptr<uint8_t>(y);
    const uint8_t* b = truth.ptr<uint8_t>(y);
    for (int x = 0; x < where.cols; ++x) {
      if (!w[x]) continue;
      ++c.truth[b[x]];
      c.hit[b[x]] += a[x] == b[x];
    }
  }
  return c;
}

double labelAgreement(const cv::Mat& estimate, const cv::Mat& truth, const cv::Mat& where,
                      int* pixels) {
  const LabelCounts c = countLabels(estimate, truth, where);
  if (pixels) *pixels = c.pixels();
  return c.accuracy();
}

}  // namespace modelcap

namespace modelcap {
namespace {

using Eigen::Vector3d;

// Closest point to p on triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
Vector3d closestOnTriangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                           const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Triangles binned in a uniform grid by their bounding boxes; nearest-surface queries search
// shells of cells outwards until no nearer triangle can be left.
class TriangleGrid {
 public:
  TriangleGrid(const TriMesh& mesh, double cell) : mesh_(mesh), cell_(cell) {
    const Aabb box = boundingBox(mesh);
    lo_ = box.min - Vector3d::Constant(cell);
    for (int k = 0; k < 3; ++k)
      dim_[k] = std::max(1, static_cast<int>(std::ceil((box.max[k] + cell - lo_[k]) / cell)));
    cells_.resize(static_cast<size_t>(dim_[0]) * dim_[1] * dim_[2]);
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      Vector3d mn = Vector3d::Constant(1e300), mx = Vector3d::Constant(-1e300);
      for (int k = 0; k < 3; ++k) {
        const Vector3d& p = mesh.positions[static_cast<size_t>(mesh.triangles[t][k])];
        mn = mn.cwiseMin(p);
        mx = mx.cwiseMax(p);
      }
      const Eigen::Vector3i a = index(mn), b = index(mx);
      for (int x = a.x(); x <= b.x(); ++x)
        for (int y = a.y(); y <= b.y(); ++y)
          for (int z = a.z(); z <= b.z(); ++z) cells_[flat(x, y, z)].push_back(static_cast<int>(t));
    }
  }

  double distance(const Vector3d& p) const {
    const Eigen::Vector3i c = index(p);
    double best = 1e300;
    const int maxShell = std::max({dim_[0], dim_[1], dim_[2]});
    for (int r = 0; r <= maxShell; ++r) {
      // Every point of a cell in shell r is at least (r - 1) cells away from p.
      if (r > 0 && (r - 1) * cell_ > best) break;
      for (int x = c.x() - r; x <= c.x() + r; ++x)
        for (int y = c.y() - r; y <= c.y() + r; ++y)
          for (int z = c.z() - r; z <= c.z() + r; ++z) {
            if (std::max({std::abs(x - c.x()), std::abs(y - c.y()), std::abs(z - c.z())}) != r)
              continue;
            if (x < 0 || y < 0 || z < 0 || x >= dim_[0] || y >= dim_[1] || z >= dim_[2]) continue;
            for (int t : cells_[flat(x, y, z)]) {
              const auto& tri = mesh_.triangles[static_cast<size_t>(t)];
              const Vector3d q = closestOnTriangle(p, mesh_.positions[static_cast<size_t>(tri[0])],
                                                   mesh_.positions[static_cast<size_t>(tri[1])],
                                                   mesh_.positions[static_cast<size_t>(tri[2])]);
              best = std::min(best, (q - p).norm());
            }
          }
    }
    return best;
  }

 private:
  Eigen::Vector3i index(const Vector3d& p) const {
    Eigen::Vector3i i;
    for (int k = 0; k < 3; ++k)
      i[k] = std::clamp(static_cast<int>(std::floor((p[k] - lo_[k]) / cell_)), 0, dim_[k] - 1);
    return i;
  }
  size_t flat(int x, int y, int z) const {
    return (static_cast<size_t>(z) * dim_[1] + static_cast<size_t>(y)) * dim_[0] +
           static_cast<size_t>(x);
  }
  const TriMesh& mesh_;
  double cell_;
  Vector3d lo_;
  int dim_[3];
  std::vector<std::vector<int>> cells_;
};

// splitmix64: a fixed pseudo-random sequence, the same on every platform.
uint64_t nextRandom(uint64_t* s) {
  uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
double unit(uint64_t* s) {
  return static_cast<double>(nextRandom(s) >> 11) * (1.0 / 9007199254740992.0);
}

}  // namespace

double psnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& where) {
  MC_CHECK(a.size() == b.size() && a.size() == where.size() && a.type() == CV_8UC3 &&
               b.type() == CV_8UC3,
           "psnr: two BGR images and a mask of one size");
  double se = 0;
  int64_t n = 0;
  for (int y = 0; y < a.rows; ++y) {
    const cv::Vec3b* pa = a.ptr<cv::Vec3b>(y);
    const cv::Vec3b* pb = b.ptr<cv::Vec3b>(y);
    const uint8_t* w = where.ptr<uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (!w[x]) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = static_cast<double>(pa[x][c]) - pb[x][c];
        se += d * d;
      }
      n += 3;
    }
  }
  if (n == 0) return 0;
  if (se == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / (se / static_cast<double>(n)));
}

std::vector<double> surfaceDistances(const TriMesh& from, const TriMesh& to, int samples) {
  std::vector<double> out;
  if (from.triangles.empty() || to.triangles.empty() || samples <= 0) return out;
  std::vector<double> cumulative;
  cumulative.reserve(from.triangles.size());
  double total = 0;
  for (const auto& t : from.triangles) {
    const Vector3d& a = from.positions[static_cast<size_t>(t[0])];
    total += 0.5 * (from.positions[static_cast<size_t>(t[1])] - a)
                       .cross(from.positions[static_cast<size_t>(t[2])] - a)
                       .norm();
    cumulative.push_back(total);
  }
  // Cells of 3 cm, coarser when that would take more than about 4 million of them (a mesh in
  // other units than metres still gets its distances, slowly, instead of exhausting memory).
  const Eigen::Vector3d size = boundingBox(to).size() + Eigen::Vector3d::Constant(0.06);
  const double cell = std::max(0.03, std::cbrt(size.prod() / 4e6));
  const TriangleGrid grid(to, cell);
  uint64_t seed = 0x6d6f64656c636170ULL;
  out.reserve(static_cast<size_t>(samples));
  for (int i = 0; i < samples; ++i) {
    const double r = unit(&seed) * total;
    const size_t t =
        std::min(static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), r) -
                                     cumulative.begin()),
                 from.triangles.size() - 1);
    double u = unit(&seed), v = unit(&seed);
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    const auto& tri = from.triangles[t];
    const Vector3d& a = from.positions[static_cast<size_t>(tri[0])];
    const Vector3d p = a + u * (from.positions[static_cast<size_t>(tri[1])] - a) +
                       v * (from.positions[static_cast<size_t>(tri[2])] - a);
    out.push_back(grid.distance(p));
  }
  return out;
}

double quantile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const double k = std::clamp(p, 0.0, 1.0) * static_cast<double>(values.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(k));
  const size_t j = std::min(i + 1, values.size() - 1);
  return values[i] + (k - static_cast<double>(i)) * (values[j] - values[i]);
}

}  // namespace modelcap
