#include "modelcap/avatar/refine.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/render/render.hpp"
#include "smooth_field.hpp"

namespace modelcap {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// Signed distance to a mask's outline in pixels, negative inside, with the outline half-way
// between the centres of an inside and an outside pixel.
cv::Mat signedDistance(const cv::Mat& mask) {
  cv::Mat in, out, inside = mask != 0, outside = mask == 0;
  cv::distanceTransform(inside, in, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::distanceTransform(outside, out, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat sd(mask.size(), CV_32F);
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const float* a = in.ptr<float>(y);
    const float* b = out.ptr<float>(y);
    float* s = sd.ptr<float>(y);
    for (int x = 0; x < mask.cols; ++x) s[x] = m[x] ? -(a[x] - 0.5f) : (b[x] - 0.5f);
  }
  return sd;
}

float sampleBilinear(const cv::Mat& f, double x, double y) {
  const int x0 = std::clamp(static_cast<int>(std::floor(x)), 0, f.cols - 1);
  const int y0 = std::clamp(static_cast<int>(std::floor(y)), 0, f.rows - 1);
  const int x1 = std::min(x0 + 1, f.cols - 1), y1 = std::min(y0 + 1, f.rows - 1);
  const float fx = static_cast<float>(std::clamp(x - x0, 0.0, 1.0));
  const float fy = static_cast<float>(std::clamp(y - y0, 0.0, 1.0));
  return (f.at<float>(y0, x0) * (1 - fx) + f.at<float>(y0, x1) * fx) * (1 - fy) +
         (f.at<float>(y1, x0) * (1 - fx) + f.at<float>(y1, x1) * fx) * fy;
}

}  // namespace

Status RefineOptions::validate() const {
  if (iterations < 0 || iterations > 100)
    return invalidArgument("refine iterations must be in 0..100");
  if (!(rimCos > 0 && rimCos < 1)) return invalidArgument("refine rimCos must be in (0, 1)");
  if (!(rimBandPx > 0)) return invalidArgument("refine rimBandPx must be > 0");
  if (!(maxStep_m > 0)) return invalidArgument("refine maxStep_m must be > 0");
  if (!(smoothness >= 0)) return invalidArgument("refine smoothness must be >= 0");
  if (!(minNormalInImage > 0 && minNormalInImage <= 1)) {
    return invalidArgument("refine minNormalInImage must be in (0, 1]");
  }
  if (solverIterations < 1) return invalidArgument("refine solverIterations must be >= 1");
  return Status::ok();
}

std::vector<std::vector<int>> vertexNeighbours(const TriMesh& mesh) {
  std::vector<std::vector<int>> nb(mesh.positions.size());
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      nb[static_cast<size_t>(t[k])].push_back(t[(k + 1) % 3]);
      nb[static_cast<size_t>(t[k])].push_back(t[(k + 2) % 3]);
    }
  }
  for (auto& n : nb) {
    std::sort(n.begin(), n.end());
    n.erase(std::unique(n.begin(), n.end()), n.end());
  }
  return nb;
}

void refineToSilhouettes(TriMesh* mesh, const std::vector<RefineView>& views,
                         const RefineOptions& o, RefineReport* report, const TriMesh* reference) {
  MC_CHECK(o.validate().isOk(), o.validate().message());
  if (views.empty() || o.iterations == 0) return;
  const auto neighbours = vertexNeighbours(*mesh);
  const int nv = mesh->numVertices();
  std::vector<cv::Mat> target;
  for (const auto& v : views) target.push_back(signedDistance(v.mask));
  const std::vector<Vector3d> start = reference ? reference->positions : mesh->positions;
  Renderer renderer;
  RenderOutput out;
  RenderOptions ro;
  std::vector<Eigen::Matrix<double, 1, 1>> offset(static_cast<size_t>(nv),
                                                  Eigen::Matrix<double, 1, 1>::Zero());
  for (int it = 0; it < o.iterations; ++it) {
    computeNormals(mesh);
    internal::SmoothFieldProblem<1> problem;
    problem.weight.assign(static_cast<size_t>(nv), Eigen::Matrix<double, 1, 1>::Zero());
    problem.rhs.assign(static_cast<size_t>(nv), Eigen::Matrix<double, 1, 1>::Zero());
    double absSum = 0;
    int rims = 0;
    const RenderMesh rm = toRenderMesh(*mesh);
    for (size_t k = 0; k < views.size(); ++k) {
      const Camera& cam = *views[k].camera;
      if (!renderer.render(rm, cam, ro, &out).isOk()) continue;
      const cv::Mat own = signedDistance(out.mask);
      const double f = 0.5 * (cam.K(0, 0) + cam.K(1, 1));
      const Vector3d c = cam.centre();
      for (int v = 0; v < nv; ++v) {
        const Vector3d& x = mesh->positions[static_cast<size_t>(v)];
        const Vector3d& n = mesh->normals[static_cast<size_t>(v)];
        const Vector3d ray = (x - c).normalized();
        const double cosine = n.dot(ray);
        if (std::abs(cosine) > o.rimCos) continue;
        const double inImage = std::sqrt(std::max(0.0, 1 - cosine * cosine));
        if (inImage < o.minNormalInImage) continue;
        const Camera::Projection pr = cam.project(x);
        if (!pr.inFront || !cam.inImage(pr.pixel)) continue;
        const double own0 = sampleBilinear(own, pr.pixel.x(), pr.pixel.y());
        if (std::abs(own0) > o.rimBandPx) continue;
        // Hidden behind another part of the mesh: not on the outline.
        const int px = std::clamp(static_cast<int>(std::lround(pr.pixel.x())), 0, cam.width - 1);
        const int py = std::clamp(static_cast<int>(std::lround(pr.pixel.y())), 0, cam.height - 1);
        const float z = out.depth.at<float>(py, px);
        if (z > 0 && pr.depth > z + 0.02) continue;
        const double want = sampleBilinear(target[k], pr.pixel.x(), pr.pixel.y()) - own0;
        // Positive `want`: the vertex lies outside the person's silhouette: move inwards.
        const double metres = -want * pr.depth / (f * inImage);
        problem.weight[static_cast<size_t>(v)](0) += 1;
        problem.rhs[static_cast<size_t>(v)](0) += std::clamp(metres, -o.maxStep_m, o.maxStep_m);
        absSum += std::abs(want);
        ++rims;
      }
    }
    if (report) {
      report->meanAbsOffsetPx.push_back(rims > 0 ? absSum / rims : 0);
      report->rimVertices.push_back(rims);
      report->iterations = it + 1;
    }
    if (rims == 0) break;
    for (auto& s : offset) s.setZero();
    internal::solveSmoothField<1>(neighbours, problem, o.smoothness, o.solverIterations, 1e-6,
                                  &offset);
    // The step, halved around any triangle it would turn over from the reference (then left
    // out there), so refining never folds the surface.
    const std::vector<Vector3d> before = mesh->positions;
    std::vector<double> scale(static_cast<size_t>(nv), 1.0);
    for (int attempt = 0; attempt < 5; ++attempt) {
      for (int v = 0; v < nv; ++v) {
        const size_t k = static_cast<size_t>(v);
        const double s = std::clamp(offset[k](0), -o.maxStep_m, o.maxStep_m) * scale[k];
        mesh->positions[k] = before[k] + s * mesh->normals[k];
      }
      bool folded = false;
      for (const auto& t : mesh->triangles) {
        auto normal = [&](const std::vector<Vector3d>& p) {
          return (p[static_cast<size_t>(t[1])] - p[static_cast<size_t>(t[0])])
              .cross(p[static_cast<size_t>(t[2])] - p[static_cast<size_t>(t[0])]);
        };
        const Vector3d ref = normal(start);
        // Only what this step turns over (a triangle already turned over stays as it is).
        if (ref.dot(normal(mesh->positions)) > 0 || ref.dot(normal(before)) <= 0) continue;
        folded = true;
        const double f = attempt >= 3 ? 0.0 : 0.5;
        for (int c = 0; c < 3; ++c) {
          const size_t k = static_cast<size_t>(t[c]);
          scale[k] *= f;
          for (int u : neighbours[k]) scale[static_cast<size_t>(u)] *= f;
        }
      }
      if (!folded) break;
      if (attempt == 4) mesh->positions = before;
    }
  }
  computeNormals(mesh);
}

}  // namespace modelcap
