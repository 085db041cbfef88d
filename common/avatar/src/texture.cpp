#include "modelcap/avatar/texture.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/avatar/refine.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// 0 below a, 1 above a + ramp, smooth in between.
double ramp(double x, double a, double width) {
  if (width <= 0) return x >= a ? 1.0 : 0.0;
  const double t = std::clamp((x - a) / width, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

cv::Vec3f bilinear(const cv::Mat& bgr, double x, double y) {
  const int x0 = std::clamp(static_cast<int>(std::floor(x)), 0, bgr.cols - 1);
  const int y0 = std::clamp(static_cast<int>(std::floor(y)), 0, bgr.rows - 1);
  const int x1 = std::min(x0 + 1, bgr.cols - 1), y1 = std::min(y0 + 1, bgr.rows - 1);
  const float fx = static_cast<float>(std::clamp(x - x0, 0.0, 1.0));
  const float fy = static_cast<float>(std::clamp(y - y0, 0.0, 1.0));
  auto at = [&](int yy, int xx) { return cv::Vec3f(bgr.at<cv::Vec3b>(yy, xx)); };
  return (at(y0, x0) * (1 - fx) + at(y0, x1) * fx) * (1 - fy) +
         (at(y1, x0) * (1 - fx) + at(y1, x1) * fx) * fy;
}

// What a view contributes: its despilled image, the distance of each pixel to the person's
// rim, the avatar's depth and the distance to the avatar's depth steps.
struct PreparedView {
  const Camera* camera = nullptr;
  cv::Mat image, mask, rimDistance, depth, edgeDistance;
};

PreparedView prepare(const TextureView& v, const TriMesh& mesh, const TextureOptions& o,
                     Renderer* renderer) {
  PreparedView p;
  p.camera = v.camera;
  p.mask = v.mask;
  p.image = v.image.clone();
  if (o.despillBandPx > 0) {
    cv::Mat inner;
    const int r = static_cast<int>(std::ceil(o.despillBandPx));
    cv::erode(v.mask, inner,
              cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
    const cv::Mat band = (v.mask != 0) & (inner == 0);
    cv::Vec3b key;
    if (v.keyColour) {
      key = *v.keyColour;
    } else if (auto k = estimateKeyColour(v.image, 4); k.isOk()) {
      key = *k;
    } else {
      key = cv::Vec3b(0, 0, 0);
    }
    if (key != cv::Vec3b(0, 0, 0)) despillInPlace(p.image, band, key);
  }
  cv::distanceTransform(v.mask, p.rimDistance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  RenderOutput out;
  RenderOptions ro;
  if (renderer->render(toRenderMesh(mesh), *v.camera, ro, &out).isOk()) p.depth = out.depth;
  // Depth steps (occluding edges inside the avatar's projection and its outline).
  cv::Mat edges(p.depth.size(), CV_8U, cv::Scalar(255));
  for (int y = 0; y < p.depth.rows; ++y) {
    for (int x = 0; x < p.depth.cols; ++x) {
      const float z = p.depth.at<float>(y, x);
      if (z <= 0) continue;
      bool step = false;
      for (const auto& [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const int xx = x + dx, yy = y + dy;
        if (xx < 0 || yy < 0 || xx >= p.depth.cols || yy >= p.depth.rows) continue;
        const float w = p.depth.at<float>(yy, xx);
        if (w > 0 && std::abs(w - z) > 0.04f) step = true;
      }
      if (step) edges.at<uint8_t>(y, x) = 0;
    }
  }
  cv::distanceTransform(edges, p.edgeDistance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return p;
}

}  // namespace

Status TextureOptions::validate() const {
  if (size < 64 || size > 8192 || (size & (size - 1)) != 0) {
    return invalidArgument(str("texture size ", size, " must be a power of two in 64..8192"));
  }
  if (!(rimMarginPx >= 0 && rimRampPx >= 0 && occlusionRampPx >= 0 && despillBandPx >= 0)) {
    return invalidArgument("texture margins and ramps must be >= 0 pixels");
  }
  if (!(visibilityTolerance_m > 0))
    return invalidArgument("texture visibilityTolerance_m must be > 0");
  if (!(minCos >= 0 && minCos < 1)) return invalidArgument("texture minCos must be in [0, 1)");
  if (!(cosPower >= 0 && cosPower <= 32))
    return invalidArgument("texture cosPower must be in [0, 32]");
  if (!(minConfidence > 0 && minConfidence <= 1))
    return invalidArgument("texture minConfidence must be in (0, 1]");
  if (!(delightGain > 0 && delightGain <= 1))
    return invalidArgument("texture delightGain must be in (0, 1]");
  return Status::ok();
}

void pullPushFill(cv::Mat* bgr, const cv::Mat& valid) {
  // Pull: a pyramid of weighted averages; push: each level's holes from the coarser level.
  std::vector<cv::Mat> colour, weight;
  cv::Mat c, w;
  bgr->convertTo(c, CV_32FC3);
  valid.convertTo(w, CV_32F, 1.0 / 255.0);
  w = cv::min(w, 1.0);
  {
    std::vector<cv::Mat> ch;
    cv::split(c, ch);
    for (auto& m : ch) m = m.mul(w);
    cv::merge(ch, c);
  }
  colour.push_back(c);
  weight.push_back(w);
  while (colour.back().cols > 1 || colour.back().rows > 1) {
    const cv::Mat& pc = colour.back();
    const cv::Mat& pw = weight.back();
    const int nw = std::max(1, (pc.cols + 1) / 2), nh = std::max(1, (pc.rows + 1) / 2);
    cv::Mat nc(nh, nw, CV_32FC3, cv::Scalar::all(0)), nwt(nh, nw, CV_32F, cv::Scalar(0));
    for (int y = 0; y < pc.rows; ++y) {
      for (int x = 0; x < pc.cols; ++x) {
        nc.at<cv::Vec3f>(y / 2, x / 2) += pc.at<cv::Vec3f>(y, x);
        nwt.at<float>(y / 2, x / 2) += pw.at<float>(y, x);
      }
    }
    // Keep the sums normalised to weights of at most 1 (premultiplied colour).
    for (int y = 0; y < nh; ++y) {
      for (int x = 0; x < nw; ++x) {
        const float s = nwt.at<float>(y, x);
        if (s > 1) {
          nc.at<cv::Vec3f>(y, x) /= s;
          nwt.at<float>(y, x) = 1;
        }
      }
    }
    colour.push_back(nc);
    weight.push_back(nwt);
  }
  for (int l = static_cast<int>(colour.size()) - 2; l >= 0; --l) {
    cv::Mat& cc = colour[static_cast<size_t>(l)];
    cv::Mat& cw = weight[static_cast<size_t>(l)];
    const cv::Mat& uc = colour[static_cast<size_t>(l + 1)];
    const cv::Mat& uw = weight[static_cast<size_t>(l + 1)];
    for (int y = 0; y < cc.rows; ++y) {
      for (int x = 0; x < cc.cols; ++x) {
        const float a = cw.at<float>(y, x);
        if (a >= 1) continue;
        const float ua = uw.at<float>(y / 2, x / 2);
        if (ua <= 0) continue;
        const cv::Vec3f coarse = uc.at<cv::Vec3f>(y / 2, x / 2) / ua;
        cc.at<cv::Vec3f>(y, x) += coarse * (1 - a);
        cw.at<float>(y, x) = 1;
      }
    }
  }
  const cv::Mat& top = colour[0];
  const cv::Mat& tw = weight[0];
  for (int y = 0; y < bgr->rows; ++y) {
    for (int x = 0; x < bgr->cols; ++x) {
      const float a = tw.at<float>(y, x);
      if (valid.at<uint8_t>(y, x)) continue;
      const cv::Vec3f v = a > 0 ? top.at<cv::Vec3f>(y, x) / a : cv::Vec3f(0, 0, 0);
      bgr->at<cv::Vec3b>(y, x) =
          cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]),
                    cv::saturate_cast<uchar>(v[2]));
    }
  }
}

namespace {

// The surface point and normal behind every texel of the atlas (a rasterization of the
// mesh in UV space), `covered` where some triangle (or its slack) reaches.
struct SurfaceBuffer {
  int size = 0;
  std::vector<Vector3d> point, normal;
  std::vector<uint8_t> covered, inChart;
  std::vector<int> triangle;                 // the triangle behind the texel
  std::vector<Eigen::Vector3f> barycentric;  // and where in it
};

SurfaceBuffer rasterizeSurface(const TriMesh& mesh, int S) {
  SurfaceBuffer b;
  b.size = S;
  const size_t n = static_cast<size_t>(S) * S;
  b.point.assign(n, Vector3d::Zero());
  b.normal.assign(n, Vector3d::Zero());
  b.covered.assign(n, 0);
  b.inChart.assign(n, 0);
  b.triangle.assign(n, -1);
  b.barycentric.assign(n, Eigen::Vector3f::Zero());
  std::vector<Vector3d> normals = mesh.normals;
  if (normals.size() != mesh.positions.size()) {
    TriMesh copy = mesh;
    computeNormals(&copy);
    normals = copy.normals;
  }
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    std::array<Vector2d, 3> uv;
    for (int k = 0; k < 3; ++k) {
      uv[static_cast<size_t>(k)] = mesh.cornerUvs.empty()
                                       ? mesh.uvs[static_cast<size_t>(tri[k])]
                                       : mesh.cornerUvs[t][static_cast<size_t>(k)];
      uv[static_cast<size_t>(k)] *= S;  // texel (i, j) covers [i, i+1) x [j, j+1)
    }
    const double area =
        (uv[1] - uv[0]).x() * (uv[2] - uv[0]).y() - (uv[1] - uv[0]).y() * (uv[2] - uv[0]).x();
    if (std::abs(area) < 1e-12) continue;
    auto bound = [&](int axis, bool hi) {
      double v = uv[0][axis];
      for (int k = 1; k < 3; ++k)
        v = hi ? std::max(v, uv[static_cast<size_t>(k)][axis])
               : std::min(v, uv[static_cast<size_t>(k)][axis]);
      return hi ? std::min(S - 1, static_cast<int>(std::ceil(v)))
                : std::max(0, static_cast<int>(std::floor(v)));
    };
    const int x0 = bound(0, false), x1 = bound(0, true), y0 = bound(1, false), y1 = bound(1, true);
    const Vector3d* p[3];
    const Vector3d* nn[3];
    for (int k = 0; k < 3; ++k) {
      p[k] = &mesh.positions[static_cast<size_t>(tri[k])];
      nn[k] = &normals[static_cast<size_t>(tri[k])];
    }
    auto edge = [](const Vector2d& a, const Vector2d& c, const Vector2d& q) {
      return (c - a).x() * (q - a).y() - (c - a).y() * (q - a).x();
    };
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Vector2d q(x + 0.5, y + 0.5);
        double w0 = edge(uv[1], uv[2], q) / area, w1 = edge(uv[2], uv[0], q) / area;
        double w2 = 1 - w0 - w1;
        // Texels a little outside the triangle take its surface where nothing else covers
        // them, so chart edges are not left to the fill.
        constexpr double kSlack = -0.02;
        if (w0 < kSlack || w1 < kSlack || w2 < kSlack) continue;
        const size_t i = static_cast<size_t>(y) * S + static_cast<size_t>(x);
        const bool inside = w0 >= 0 && w1 >= 0 && w2 >= 0;
        if (!inside && b.inChart[i]) continue;
        w0 = std::max(w0, 0.0);
        w1 = std::max(w1, 0.0);
        w2 = std::max(w2, 0.0);
        const double ws = w0 + w1 + w2;
        b.point[i] = (w0 * *p[0] + w1 * *p[1] + w2 * *p[2]) / ws;
        b.normal[i] = (w0 * *nn[0] + w1 * *nn[1] + w2 * *nn[2]).normalized();
        b.covered[i] = 1;
        b.triangle[i] = static_cast<int>(t);
        b.barycentric[i] = Eigen::Vector3f(static_cast<float>(w0 / ws), static_cast<float>(w1 / ws),
                                           static_cast<float>(w2 / ws));
        if (inside) b.inChart[i] = 1;
      }
    }
  }
  return b;
}

struct Sample {
  cv::Vec3f colour;
  double weight = 0;     // for blending: cos^cosPower x the rim and occlusion ramps
  double fitWeight = 0;  // for the lighting fit: cos^2 x the ramps
  Vector3d normalInCamera;
};

// The colour view `v` gives surface point p (normal n), if it sees it.
bool sampleView(const PreparedView& view, const Vector3d& centre, const Vector3d& p,
                const Vector3d& n, const TextureOptions& o, Sample* out) {
  const Vector3d toCam = (centre - p).normalized();
  const double c = n.dot(toCam);
  if (c < o.minCos) return false;
  const Camera::Projection pr = view.camera->project(p);
  if (!pr.inFront || !view.camera->inImage(pr.pixel)) return false;
  const int px = std::clamp(static_cast<int>(std::lround(pr.pixel.x())), 0, view.mask.cols - 1);
  const int py = std::clamp(static_cast<int>(std::lround(pr.pixel.y())), 0, view.mask.rows - 1);
  if (!view.mask.at<uint8_t>(py, px)) return false;
  const float z = view.depth.empty() ? 0.f : view.depth.at<float>(py, px);
  if (z > 0 && pr.depth > z + o.visibilityTolerance_m) return false;
  double ramps = ramp(view.rimDistance.at<float>(py, px), o.rimMarginPx, o.rimRampPx);
  if (!view.edgeDistance.empty()) {
    ramps *= ramp(view.edgeDistance.at<float>(py, px), 0.5, o.occlusionRampPx);
  }
  const double w = std::pow(c, o.cosPower) * ramps;
  if (w <= 1e-6) return false;
  out->fitWeight = c * c * ramps;
  out->colour = bilinear(view.image, pr.pixel.x(), pr.pixel.y());
  out->weight = w;
  out->normalInCamera = view.camera->R * n;
  return true;
}

// Points seen by several views, for the lighting fit: log intensities, weights, normals.
struct LightingPoint {
  std::vector<double> logI, w;
  std::vector<Vector3d> n;
};

// Weighted RMS of the log-intensity residuals after removing each point's albedo.
double lightingResidual(const std::vector<LightingPoint>& pts, const CameraLighting& L) {
  double se = 0, sw = 0;
  for (const auto& q : pts) {
    double mean = 0, wsum = 0;
    const size_t k = q.logI.size();
    double r[8];
    for (size_t i = 0; i < k; ++i) {
      r[i] = q.logI[i] - std::log(std::max(L.shading(q.n[i]), 0.05));
      mean += q.w[i] * r[i];
      wsum += q.w[i];
    }
    mean /= wsum;
    for (size_t i = 0; i < k; ++i) {
      se += q.w[i] * (r[i] - mean) * (r[i] - mean);
      sw += q.w[i];
    }
  }
  return sw > 0 ? std::sqrt(se / sw) : 0;
}

Vector3d sphereDirection(double theta, double phi) {
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), -std::cos(theta)};
}

// Grid search over directions (theta from the camera's axis towards the scene, phi around
// it) and ambient levels, then a shrinking pattern search.
CameraLighting fitLighting(const std::vector<LightingPoint>& pts) {
  CameraLighting best;
  best.estimated = true;
  double bestR = 1e300, bt = 0, bp = 0;
  for (int it = 0; it <= 6; ++it) {
    const double theta = it * (M_PI / 12);  // 0..90 degrees off the axis
    const int nphi = it == 0 ? 1 : 12;
    for (int ip = 0; ip < nphi; ++ip) {
      const double phi = ip * (2 * M_PI / nphi);
      for (int ia = 0; ia <= 9; ++ia) {
        CameraLighting L;
        L.estimated = true;
        L.ambient = 0.05 + 0.1 * ia;
        L.direction = sphereDirection(theta, phi);
        const double r = lightingResidual(pts, L);
        if (r < bestR) {
          bestR = r;
          best = L;
          bt = theta;
          bp = phi;
        }
      }
    }
  }
  double st = M_PI / 24, sp = M_PI / 12, sa = 0.05;
  for (int round = 0; round < 24; ++round) {
    bool improved = false;
    for (const auto& d : {std::array<double, 3>{1, 0, 0},
                          {-1, 0, 0},
                          {0, 1, 0},
                          {0, -1, 0},
                          {0, 0, 1},
                          {0, 0, -1}}) {
      const double t = std::clamp(bt + d[0] * st, 0.0, M_PI / 2), p = bp + d[1] * sp;
      const double a = std::clamp(best.ambient + d[2] * sa, 0.0, 0.98);
      CameraLighting L;
      L.estimated = true;
      L.ambient = a;
      L.direction = sphereDirection(t, p);
      const double r = lightingResidual(pts, L);
      if (r < bestR - 1e-12) {
        bestR = r;
        best = L;
        bt = t;
        bp = p;
        improved = true;
      }
    }
    if (!improved) {
      st *= 0.5;
      sp *= 0.5;
      sa *= 0.5;
    }
  }
  best.residual = bestR;
  return best;
}

}  // namespace

cv::Mat bakeTexture(const TriMesh& mesh, const std::vector<TextureView>& views,
                    const TextureOptions& o, TextureReport* report) {
  MC_CHECK(o.validate().isOk(), o.validate().message());
  const int S = o.size;
  Renderer renderer;
  std::vector<PreparedView> pv;
  std::vector<Vector3d> centres;
  for (const auto& v : views) {
    pv.push_back(prepare(v, mesh, o, &renderer));
    centres.push_back(v.camera->centre());
  }
  const SurfaceBuffer surf = rasterizeSurface(mesh, S);
  const size_t nTex = static_cast<size_t>(S) * S;

  // The lighting, from every 3rd texel in each direction seen by two views or more.
  CameraLighting lighting;
  int lightingSamples = 0;
  if (o.delight && pv.size() >= 2) {
    std::vector<LightingPoint> pts;
    Sample smp;
    for (int y = 1; y < S; y += 3) {
      for (int x = 1; x < S; x += 3) {
        const size_t i = static_cast<size_t>(y) * S + static_cast<size_t>(x);
        if (!surf.inChart[i]) continue;
        LightingPoint q;
        for (size_t v = 0; v < pv.size() && q.logI.size() < 8; ++v) {
          if (!sampleView(pv[v], centres[v], surf.point[i], surf.normal[i], o, &smp)) continue;
          const double grey = (smp.colour[0] + smp.colour[1] + smp.colour[2]) / 3.0;
          if (grey < 12 || grey > 250 || smp.fitWeight < 0.05) continue;
          q.logI.push_back(std::log(grey));
          q.w.push_back(smp.fitWeight);
          q.n.push_back(smp.normalInCamera);
        }
        if (q.logI.size() >= 2) pts.push_back(std::move(q));
      }
    }
    lightingSamples = static_cast<int>(pts.size());
    if (pts.size() > 3000) {  // a deterministic subset bounds the fit's cost
      std::vector<LightingPoint> subset;
      const double step = static_cast<double>(pts.size()) / 3000.0;
      for (int k = 0; k < 3000; ++k)
        subset.push_back(std::move(pts[static_cast<size_t>(k * step)]));
      pts = std::move(subset);
    }
    if (pts.size() >= 200) {
      CameraLighting flat;
      flat.estimated = false;
      flat.ambient = 1.0;
      const double flatR = lightingResidual(pts, flat);
      CameraLighting fit = fitLighting(pts);
      fit.residualFlat = flatR;
      if (fit.residual < o.delightGain * flatR) {
        lighting = fit;
      } else {
        lighting.residual = lighting.residualFlat = flatR;
      }
    }
  }

  // Every texel's blend of the views, and its confidence (the sum of the views' weights).
  std::vector<cv::Vec3f> colour(nTex, cv::Vec3f(0, 0, 0));
  std::vector<float> confidence(nTex, 0.f);
  Sample smp;
  for (size_t i = 0; i < nTex; ++i) {
    if (!surf.covered[i]) continue;
    cv::Vec3f sum(0, 0, 0);
    double wsum = 0;
    for (size_t v = 0; v < pv.size(); ++v) {
      if (!sampleView(pv[v], centres[v], surf.point[i], surf.normal[i], o, &smp)) continue;
      cv::Vec3f c = smp.colour;
      if (lighting.estimated)
        c /= static_cast<float>(std::max(lighting.shading(smp.normalInCamera), 0.2));
      sum += c * static_cast<float>(smp.weight);
      wsum += smp.weight;
    }
    if (wsum <= 0) continue;
    colour[i] = sum / static_cast<float>(wsum);
    confidence[i] = static_cast<float>(wsum);
  }
  // The surface's own colour at every vertex (from the confident texels around it), spread
  // over the mesh to the vertices no view saw: what hidden or grazing texels fall back on,
  // so a hidden armpit takes the colour of the skin around it, not of its atlas neighbour.
  const size_t nv = mesh.positions.size();
  std::vector<cv::Vec3f> vcol(nv, cv::Vec3f(0, 0, 0));
  std::vector<float> vw(nv, 0.f);
  for (size_t i = 0; i < nTex; ++i) {
    if (confidence[i] < o.minConfidence || surf.triangle[i] < 0) continue;
    const Eigen::Vector3i& tri = mesh.triangles[static_cast<size_t>(surf.triangle[i])];
    for (int k = 0; k < 3; ++k) {
      const float w = surf.barycentric[i][k];
      vcol[static_cast<size_t>(tri[k])] += colour[i] * w;
      vw[static_cast<size_t>(tri[k])] += w;
    }
  }
  {
    const std::vector<std::vector<int>> nb = vertexNeighbours(mesh);
    std::vector<uint8_t> known(nv, 0);
    for (size_t v = 0; v < nv; ++v) {
      if (vw[v] > 0) {
        vcol[v] /= vw[v];
        known[v] = 1;
      }
    }
    // Rings of unknown vertices take the mean of their known neighbours, outwards.
    for (bool grew = true; grew;) {
      grew = false;
      std::vector<uint8_t> next = known;
      for (size_t v = 0; v < nv; ++v) {
        if (known[v]) continue;
        cv::Vec3f sum(0, 0, 0);
        int n = 0;
        for (int u : nb[v]) {
          if (!known[static_cast<size_t>(u)]) continue;
          sum += vcol[static_cast<size_t>(u)];
          ++n;
        }
        if (n == 0) continue;
        vcol[v] = sum / static_cast<float>(n);
        next[v] = 1;
        grew = true;
      }
      known = std::move(next);
    }
  }
  cv::Mat atlas(S, S, CV_8UC3, cv::Scalar(128, 128, 128));
  cv::Mat valid(S, S, CV_8U, cv::Scalar(0));
  for (size_t i = 0; i < nTex; ++i) {
    if (!surf.covered[i] || surf.triangle[i] < 0) continue;
    const Eigen::Vector3i& tri = mesh.triangles[static_cast<size_t>(surf.triangle[i])];
    cv::Vec3f fallback(0, 0, 0);
    for (int k = 0; k < 3; ++k)
      fallback += vcol[static_cast<size_t>(tri[k])] * surf.barycentric[i][k];
    const float a = std::min(1.f, confidence[i] / static_cast<float>(o.minConfidence));
    const cv::Vec3f col = colour[i] * a + fallback * (1 - a);
    const int y = static_cast<int>(i / static_cast<size_t>(S)),
              x = static_cast<int>(i % static_cast<size_t>(S));
    atlas.at<cv::Vec3b>(y, x) =
        cv::Vec3b(cv::saturate_cast<uchar>(col[0]), cv::saturate_cast<uchar>(col[1]),
                  cv::saturate_cast<uchar>(col[2]));
    if (confidence[i] > 0) valid.at<uint8_t>(y, x) = 255;
  }
  if (report) {
    size_t charts = 0, seen = 0;
    for (size_t i = 0; i < nTex; ++i) {
      if (!surf.inChart[i]) continue;
      ++charts;
      if (valid.at<uint8_t>(static_cast<int>(i / static_cast<size_t>(S)),
                            static_cast<int>(i % static_cast<size_t>(S))))
        ++seen;
    }
    report->seenFraction = charts ? static_cast<double>(seen) / static_cast<double>(charts) : 0;
    report->lighting = lighting;
    report->lightingSamples = lightingSamples;
  }
  // The space between the charts, from the charts' edges (filtering never reaches a grey
  // gutter).
  cv::Mat covered(S, S, CV_8U, cv::Scalar(0));
  for (size_t i = 0; i < nTex; ++i) {
    if (surf.covered[i])
      covered.at<uint8_t>(static_cast<int>(i / static_cast<size_t>(S)),
                          static_cast<int>(i % static_cast<size_t>(S))) = 255;
  }
  pullPushFill(&atlas, covered);
  return atlas;
}

}  // namespace modelcap
