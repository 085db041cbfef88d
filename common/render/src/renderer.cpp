#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap {
namespace {

constexpr int kSubBits = 8;  // 24.8 fixed-point screen coordinates
constexpr int64_t kSub = 1 << kSubBits;
constexpr double kGuardPx = 524288.0;  // 2^19 px: guard band (keeps products < 2^57)

// Outside flags of a camera-space vertex.
enum : uint8_t { kNear = 1, kLeft = 2, kRight = 4, kTop = 8, kBottom = 16 };

struct ClipVertex {
  Eigen::Vector3d p;     // camera space
  Eigen::Vector3d bary;  // barycentric coordinates in the original triangle
};

// A triangle ready for scan conversion: positive area in fixed-point canvas coordinates.
struct Prim {
  int32_t X[3], Y[3];    // fixed-point canvas coordinates
  float iz[3];           // 1 / camera z of the vertices
  double izA, izB, izC;  // 1/z plane: iz(x, y) = izA * x + izB * y + izC (x, y in pixels)
  double invArea;        // 1 / (2 * area) in fixed-point units
  int32_t tri;           // source triangle
  int32_t clip;          // -1, or index of 3 barycentric rows in clipBary
  uint8_t corner[3];     // for unclipped prims: which triangle corner each vertex is
  bool backFacing;
};

inline int64_t edgeAt(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t px, int64_t py) {
  return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

inline float izAt(const Prim& p, int x, int y) {
  return static_cast<float>(p.izA * static_cast<double>(x) +
                            (p.izB * static_cast<double>(y) + p.izC));
}

inline cv::Vec3f sampleBilinear(const cv::Mat& tex, float u, float v, TextureWrap wrap) {
  const int w = tex.cols, h = tex.rows;
  float x = u * static_cast<float>(w) - 0.5f, y = v * static_cast<float>(h) - 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const float ax = x - fx, ay = y - fy;
  int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy), x1 = x0 + 1, y1 = y0 + 1;
  auto fix = [wrap](int i, int n) {
    if (wrap == TextureWrap::kRepeat) {
      i %= n;
      return i < 0 ? i + n : i;
    }
    return std::clamp(i, 0, n - 1);
  };
  x0 = fix(x0, w);
  x1 = fix(x1, w);
  y0 = fix(y0, h);
  y1 = fix(y1, h);
  const cv::Vec3b* r0 = tex.ptr<cv::Vec3b>(y0);
  const cv::Vec3b* r1 = tex.ptr<cv::Vec3b>(y1);
  cv::Vec3f out;
  for (int c = 0; c < 3; ++c) {
    const float top =
        static_cast<float>(r0[x0][c]) * (1.0f - ax) + static_cast<float>(r0[x1][c]) * ax;
    const float bot =
        static_cast<float>(r1[x0][c]) * (1.0f - ax) + static_cast<float>(r1[x1][c]) * ax;
    out[c] = top * (1.0f - ay) + bot * ay;
  }
  return out;
}

inline uint8_t toByte(float v) {
  if (!(v > 0.0f)) return 0;
  if (v >= 255.0f) return 255;
  return static_cast<uint8_t>(v + 0.5f);
}

}  // namespace

struct Renderer::Impl {
  // Per-view scratch, reused between renders.
  std::vector<Eigen::Vector3d> camPos;
  std::vector<float> sx, sy;    // canvas pixel coordinates
  std::vector<int32_t> fx, fy;  // fixed-point canvas coordinates
  std::vector<uint8_t> outFlags;
  std::vector<Prim> prims;
  std::vector<Eigen::Vector3f> clipBary;             // 3 rows per clipped prim
  std::vector<Eigen::Vector3f> normals;              // computed when the mesh has none
  cv::Mat zbuf;                                      // CV_32F 1/z, 0 = empty
  cv::Mat ids;                                       // CV_32S prim index, -1 = empty
  int boxX0 = 0, boxY0 = 0, boxX1 = -1, boxY1 = -1;  // the pixels rasterized into, inclusive
  // Canvas images when the camera has distortion.
  RenderOutput canvas;
  // Distortion cache.
  Eigen::Matrix3d cacheK = Eigen::Matrix3d::Zero();
  Eigen::VectorXd cacheDist;
  int cacheW = 0, cacheH = 0;
  cv::Mat mapX, mapY;  // output pixel -> canvas pixel
  internal::RealismScratch realism;
  int canvasW = 0, canvasH = 0, canvasOx = 0, canvasOy = 0;

  void prepareDistortion(const Camera& cam);
  void addPrim(const Eigen::Vector3d* pc, const Eigen::Vector3d* bary, bool clipped, int tri,
               const Eigen::Matrix3d& K, double ox, double oy, int w, int h, bool cull,
               Stats& stats);
  // The same with the corners' canvas positions given (px, py: pixels; iz: 1 / camera z).
  void addProjected(const double* px, const double* py, const double* iz,
                    const Eigen::Vector3d* bary, bool clipped, int tri, int w, int h, bool cull,
                    Stats& stats);
  std::vector<double> vpx, vpy, viz;  // per vertex, for the unclipped triangles
  void rasterize(const Prim& p, int primIndex, int w, int h);
};

Renderer::Renderer() : impl_(new Impl) {}
Renderer::~Renderer() {
  delete impl_;
}

void Renderer::Impl::prepareDistortion(const Camera& cam) {
  if (cam.K == cacheK && cam.dist.size() == cacheDist.size() && cam.dist == cacheDist &&
      cam.width == cacheW && cam.height == cacheH && !mapX.empty()) {
    return;
  }
  cacheK = cam.K;
  cacheDist = cam.dist;
  cacheW = cam.width;
  cacheH = cam.height;
  mapX.create(cam.height, cam.width, CV_32F);
  mapY.create(cam.height, cam.width, CV_32F);
  double minX = 0, minY = 0, maxX = cam.width - 1, maxY = cam.height - 1;
  std::vector<Eigen::Vector2d> ideal(static_cast<size_t>(cam.width) * cam.height);
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector2d q = cam.undistortPixel({x, y});
      ideal[static_cast<size_t>(y) * cam.width + x] = q;
      if (std::isfinite(q.x()) && std::isfinite(q.y())) {
        minX = std::min(minX, q.x());
        maxX = std::max(maxX, q.x());
        minY = std::min(minY, q.y());
        maxY = std::max(maxY, q.y());
      }
    }
  }
  // Keep the canvas bounded for wild distortion (outside it the backdrop shows).
  minX = std::max(minX, -1.5 * cam.width);
  minY = std::max(minY, -1.5 * cam.height);
  maxX = std::min(maxX, 2.5 * cam.width);
  maxY = std::min(maxY, 2.5 * cam.height);
  canvasOx = static_cast<int>(std::floor(minX)) - 2;
  canvasOy = static_cast<int>(std::floor(minY)) - 2;
  canvasW = static_cast<int>(std::ceil(maxX)) + 3 - canvasOx;
  canvasH = static_cast<int>(std::ceil(maxY)) + 3 - canvasOy;
  for (int y = 0; y < cam.height; ++y) {
    float* mx = mapX.ptr<float>(y);
    float* my = mapY.ptr<float>(y);
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector2d q = ideal[static_cast<size_t>(y) * cam.width + x];
      mx[x] = std::isfinite(q.x()) ? static_cast<float>(q.x() - canvasOx) : -1e6f;
      my[x] = std::isfinite(q.y()) ? static_cast<float>(q.y() - canvasOy) : -1e6f;
    }
  }
}

void Renderer::Impl::addPrim(const Eigen::Vector3d* pc, const Eigen::Vector3d* bary, bool clipped,
                             int tri, const Eigen::Matrix3d& K, double ox, double oy, int w, int h,
                             bool cull, Stats& stats) {
  double px[3], py[3], iz[3];
  for (int k = 0; k < 3; ++k) {
    iz[k] = 1.0 / pc[k].z();
    px[k] = (K(0, 0) * pc[k].x() + K(0, 1) * pc[k].y()) * iz[k] + K(0, 2) - ox;
    py[k] = K(1, 1) * pc[k].y() * iz[k] + K(1, 2) - oy;
  }
  addProjected(px, py, iz, bary, clipped, tri, w, h, cull, stats);
}

void Renderer::Impl::addProjected(const double* px, const double* py, const double* iz,
                                  const Eigen::Vector3d* bary, bool clipped, int tri, int w, int h,
                                  bool cull, Stats& stats) {
  Prim p;
  for (int k = 0; k < 3; ++k) {
    p.X[k] = static_cast<int32_t>(std::floor(px[k] * kSub + 0.5));
    p.Y[k] = static_cast<int32_t>(std::floor(py[k] * kSub + 0.5));
    p.iz[k] = static_cast<float>(iz[k]);
  }
  int64_t area = edgeAt(p.X[0], p.Y[0], p.X[1], p.Y[1], p.X[2], p.Y[2]);
  if (area == 0) return;
  // Front-facing (counter-clockwise in the world) appears with negative area in y-down pixels.
  p.backFacing = area > 0;
  if (p.backFacing && cull) return;
  uint8_t order[3] = {0, 1, 2};
  if (area < 0) {
    std::swap(p.X[1], p.X[2]);
    std::swap(p.Y[1], p.Y[2]);
    std::swap(p.iz[1], p.iz[2]);
    std::swap(order[1], order[2]);
    area = -area;
  }
  // Bounding box in pixels (centres at integer coordinates), clamped to the canvas.
  const int32_t minX = std::min({p.X[0], p.X[1], p.X[2]}),
                maxX = std::max({p.X[0], p.X[1], p.X[2]});
  const int32_t minY = std::min({p.Y[0], p.Y[1], p.Y[2]}),
                maxY = std::max({p.Y[0], p.Y[1], p.Y[2]});
  const int x0 = std::max(0, (minX + static_cast<int32_t>(kSub) - 1) >> kSubBits);
  const int x1 = std::min(w - 1, maxX >> kSubBits);
  const int y0 = std::max(0, (minY + static_cast<int32_t>(kSub) - 1) >> kSubBits);
  const int y1 = std::min(h - 1, maxY >> kSubBits);
  if (x0 > x1 || y0 > y1) return;
  p.invArea = 1.0 / static_cast<double>(area);
  // 1/z plane from the exact (unrounded) vertex positions: near the near plane 1/z changes
  // fast across the screen, and the 1/256 px rounding would show in the depth far away.
  {
    const double X0 = px[0], Y0 = py[0], X1 = px[order[1]], Y1 = py[order[1]];
    const double X2 = px[order[2]], Y2 = py[order[2]];
    const double d = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0);
    const double z0 = iz[0], z1 = iz[order[1]], z2 = iz[order[2]];
    p.izA = ((z1 - z0) * (Y2 - Y0) - (z2 - z0) * (Y1 - Y0)) / d;
    p.izB = ((z2 - z0) * (X1 - X0) - (z1 - z0) * (X2 - X0)) / d;
    p.izC = z0 - p.izA * X0 - p.izB * Y0;
  }
  p.tri = tri;
  if (clipped) {
    p.clip = static_cast<int32_t>(clipBary.size());
    for (int k = 0; k < 3; ++k) clipBary.push_back(bary[order[k]].cast<float>());
    p.corner[0] = p.corner[1] = p.corner[2] = 0;
  } else {
    p.clip = -1;
    for (int k = 0; k < 3; ++k) p.corner[k] = order[k];
  }
  prims.push_back(p);
  ++stats.primitives;
  rasterize(prims.back(), static_cast<int>(prims.size()) - 1, w, h);
}

void Renderer::Impl::rasterize(const Prim& p, int primIndex, int w, int h) {
  const int32_t minX = std::min({p.X[0], p.X[1], p.X[2]}),
                maxX = std::max({p.X[0], p.X[1], p.X[2]});
  const int32_t minY = std::min({p.Y[0], p.Y[1], p.Y[2]}),
                maxY = std::max({p.Y[0], p.Y[1], p.Y[2]});
  const int x0 = std::max(0, (minX + static_cast<int32_t>(kSub) - 1) >> kSubBits);
  const int x1 = std::min(w - 1, maxX >> kSubBits);
  const int y0 = std::max(0, (minY + static_cast<int32_t>(kSub) - 1) >> kSubBits);
  const int y1 = std::min(h - 1, maxY >> kSubBits);
  // Edge k is opposite vertex k: (1->2), (2->0), (0->1). Inside: E >= 0 on top-left edges,
  // E > 0 elsewhere (bias -1 turns that into >= 0 for integers).
  int64_t stepX[3], stepY[3], row[3];
  const int64_t px0 = int64_t(x0) * kSub, py0 = int64_t(y0) * kSub;
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    const int64_t dx = int64_t(p.X[b]) - p.X[a], dy = int64_t(p.Y[b]) - p.Y[a];
    const bool topLeft = dy < 0 || (dy == 0 && dx > 0);
    row[k] = edgeAt(p.X[a], p.Y[a], p.X[b], p.Y[b], px0, py0) + (topLeft ? 0 : -1);
    stepX[k] = -dy * kSub;
    stepY[k] = dx * kSub;
  }
  (void)h;
  if (x0 <= x1 && y0 <= y1) {
    boxX0 = std::min(boxX0, x0);
    boxX1 = std::max(boxX1, x1);
    boxY0 = std::min(boxY0, y0);
    boxY1 = std::max(boxY1, y1);
  }
  for (int y = y0; y <= y1; ++y) {
    int64_t e0 = row[0], e1 = row[1], e2 = row[2];
    float* zrow = zbuf.ptr<float>(y);
    int32_t* idrow = ids.ptr<int32_t>(y);
    const double rowIz = p.izB * static_cast<double>(y) + p.izC;
    bool seen = false;
    for (int x = x0; x <= x1; ++x) {
      if ((e0 | e1 | e2) >= 0) {
        seen = true;
        const float iz = static_cast<float>(p.izA * static_cast<double>(x) + rowIz);
        if (iz > zrow[x]) {
          zrow[x] = iz;
          idrow[x] = primIndex;
        }
      } else if (seen) {
        break;  // convex: the span on this row is over
      }
      e0 += stepX[0];
      e1 += stepX[1];
      e2 += stepX[2];
    }
    row[0] += stepY[0];
    row[1] += stepY[1];
    row[2] += stepY[2];
  }
}

Status Renderer::render(const RenderMesh& mesh, const Camera& camera, const RenderOptions& options,
                        RenderOutput* out) {
  MC_CHECK(out != nullptr, "render: null output");
  MC_RETURN_IF_ERROR(camera.validate());
  MC_RETURN_IF_ERROR(options.validate());
  MC_RETURN_IF_ERROR(mesh.validate());
  Impl& m = *impl_;
  stats_ = {};
  const bool distorted = camera.hasDistortion();
  int w = camera.width, h = camera.height;
  double ox = 0, oy = 0;
  if (distorted) {
    m.prepareDistortion(camera);
    w = m.canvasW;
    h = m.canvasH;
    ox = m.canvasOx;
    oy = m.canvasOy;
  }
  RenderOutput& target = distorted ? m.canvas : *out;
  target.colour.create(h, w, CV_8UC3);
  target.mask.create(h, w, CV_8U);
  target.labels.create(h, w, CV_8U);
  target.depth.create(h, w, CV_32F);
  // The buffers are written inside the last render's box alone: clearing that is enough when
  // the canvas is the same.
  if (m.zbuf.rows == h && m.zbuf.cols == w && m.ids.rows == h && m.ids.cols == w) {
    if (m.boxX0 <= m.boxX1 && m.boxY0 <= m.boxY1) {
      const cv::Rect last(m.boxX0, m.boxY0, m.boxX1 - m.boxX0 + 1, m.boxY1 - m.boxY0 + 1);
      m.zbuf(last).setTo(0.0f);
      m.ids(last).setTo(-1);
    }
  } else {
    m.zbuf.create(h, w, CV_32F);
    m.ids.create(h, w, CV_32S);
    m.zbuf.setTo(0.0f);
    m.ids.setTo(-1);
  }
  m.boxX0 = w;
  m.boxY0 = h;
  m.boxX1 = -1;
  m.boxY1 = -1;

  // Vertex stage.
  const size_t nv = mesh.positions.size();
  m.camPos.resize(nv);
  m.outFlags.resize(nv);
  m.vpx.resize(nv);
  m.vpy.resize(nv);
  m.viz.resize(nv);
  const Eigen::Matrix3d& K = camera.K;
  const double nearZ = options.nearPlane;
  // Guard planes in normalised coordinates: x/z in [gxLo, gxHi], y/z in [gyLo, gyHi].
  const double gxLo = (-kGuardPx + ox - K(0, 2)) / K(0, 0),
               gxHi = (kGuardPx + ox - K(0, 2)) / K(0, 0);
  const double gyLo = (-kGuardPx + oy - K(1, 2)) / K(1, 1),
               gyHi = (kGuardPx + oy - K(1, 2)) / K(1, 1);
  const double skewX = K(0, 1) / K(0, 0);
  for (size_t i = 0; i < nv; ++i) {
    const Eigen::Vector3d pc = camera.R * mesh.positions[i].cast<double>() + camera.t;
    m.camPos[i] = pc;
    uint8_t f = 0;
    if (pc.z() <= nearZ) {
      f = kNear;
    } else {
      const double iz = 1.0 / pc.z();
      m.viz[i] = iz;
      m.vpx[i] = (K(0, 0) * pc.x() + K(0, 1) * pc.y()) * iz + K(0, 2) - ox;
      m.vpy[i] = K(1, 1) * pc.y() * iz + K(1, 2) - oy;
      const double xn = (pc.x() + skewX * pc.y()) / pc.z(), yn = pc.y() / pc.z();
      if (xn < gxLo) f |= kLeft;
      if (xn > gxHi) f |= kRight;
      if (yn < gyLo) f |= kTop;
      if (yn > gyHi) f |= kBottom;
    }
    m.outFlags[i] = f;
  }

  // Triangle stage: cull, clip, scan-convert.
  m.prims.clear();
  m.clipBary.clear();
  const Eigen::Vector3d ident[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                    Eigen::Vector3d::UnitZ()};
  for (size_t ti = 0; ti < mesh.triangles.size(); ++ti) {
    const Eigen::Vector3i& tri = mesh.triangles[ti];
    const uint8_t f0 = m.outFlags[static_cast<size_t>(tri[0])];
    const uint8_t f1 = m.outFlags[static_cast<size_t>(tri[1])];
    const uint8_t f2 = m.outFlags[static_cast<size_t>(tri[2])];
    if (f0 & f1 & f2) continue;  // entirely behind one plane
    const Eigen::Vector3d pc[3] = {m.camPos[static_cast<size_t>(tri[0])],
                                   m.camPos[static_cast<size_t>(tri[1])],
                                   m.camPos[static_cast<size_t>(tri[2])]};
    if ((f0 | f1 | f2) == 0) {
      const size_t a = static_cast<size_t>(tri[0]), b = static_cast<size_t>(tri[1]),
                   c = static_cast<size_t>(tri[2]);
      const double px[3] = {m.vpx[a], m.vpx[b], m.vpx[c]};
      const double py[3] = {m.vpy[a], m.vpy[b], m.vpy[c]};
      const double iz[3] = {m.viz[a], m.viz[b], m.viz[c]};
      m.addProjected(px, py, iz, ident, false, static_cast<int>(ti), w, h, options.cullBackFaces,
                     stats_);
      continue;
    }
    // Sutherland-Hodgman against the planes some vertex violates (all through the camera
    // centre except the near plane), in camera space.
    ++stats_.clipped;
    const uint8_t any = f0 | f1 | f2;
    ClipVertex polyA[16], polyB[16];
    int n = 3;
    for (int k = 0; k < 3; ++k) polyA[k] = {pc[k], ident[k]};
    ClipVertex* in = polyA;
    ClipVertex* outPoly = polyB;
    for (uint8_t plane : {kNear, kLeft, kRight, kTop, kBottom}) {
      if (plane == kNear && !(any & kNear)) continue;
      auto dist = [&](const Eigen::Vector3d& q) {
        const double xs = q.x() + skewX * q.y();
        switch (plane) {
          case kNear:
            return q.z() - nearZ;
          case kLeft:
            return xs - gxLo * q.z();
          case kRight:
            return gxHi * q.z() - xs;
          case kTop:
            return q.y() - gyLo * q.z();
          default:
            return gyHi * q.z() - q.y();
        }
      };
      // Near clipping can create vertices beyond a guard plane no input vertex crossed, so
      // the guard planes are tested on the current polygon.
      bool crosses = plane == kNear;
      for (int k = 0; k < n && !crosses; ++k) crosses = dist(in[k].p) < 0;
      if (!crosses) continue;
      int nOut = 0;
      for (int k = 0; k < n; ++k) {
        const ClipVertex& a = in[k];
        const ClipVertex& b = in[(k + 1) % n];
        const double da = dist(a.p), db = dist(b.p);
        if (da >= 0) outPoly[nOut++] = a;
        if ((da >= 0) != (db >= 0)) {
          const double s = da / (da - db);
          outPoly[nOut++] = {a.p + s * (b.p - a.p), a.bary + s * (b.bary - a.bary)};
        }
      }
      std::swap(in, outPoly);
      n = nOut;
      if (n < 3) break;
    }
    for (int k = 1; k + 1 < n; ++k) {
      const Eigen::Vector3d p3[3] = {in[0].p, in[k].p, in[k + 1].p};
      const Eigen::Vector3d b3[3] = {in[0].bary, in[k].bary, in[k + 1].bary};
      if (p3[0].z() <= 0 || p3[1].z() <= 0 || p3[2].z() <= 0) continue;
      m.addPrim(p3, b3, true, static_cast<int>(ti), K, ox, oy, w, h, options.cullBackFaces, stats_);
    }
  }

  // Resolve: deferred shading of the visible pixels.
  const bool shade = options.shade;
  const std::vector<Eigen::Vector3f>* normals = &mesh.normals;
  if (shade && mesh.normals.empty()) {
    m.normals = computeVertexNormals(mesh);
    normals = &m.normals;
  }
  Eigen::Vector3f light = options.lightDirection.normalized();
  if (options.lightInCameraFrame) light = (camera.R.transpose().cast<float>() * light).normalized();
  const bool hasUv = !mesh.uvs.empty();
  const bool hasColours = !mesh.vertexColours.empty();
  const bool useTexture0 = mesh.triangleTexture.empty() && !mesh.textures.empty() && hasUv;
  const cv::Vec3f defaultAlbedo(options.defaultAlbedo[0], options.defaultAlbedo[1],
                                options.defaultAlbedo[2]);
  const cv::Vec3b bg = options.background;
  int covered = 0;
  // Outside the box nothing was drawn: the background, at memset speed.
  target.colour.setTo(cv::Scalar(bg[0], bg[1], bg[2]));
  target.mask.setTo(0);
  target.labels.setTo(0);
  target.depth.setTo(0.0f);
  for (int y = m.boxY0; y <= m.boxY1; ++y) {
    const int32_t* idrow = m.ids.ptr<int32_t>(y);
    cv::Vec3b* crow = target.colour.ptr<cv::Vec3b>(y);
    uint8_t* mrow = target.mask.ptr<uint8_t>(y);
    uint8_t* lrow = target.labels.ptr<uint8_t>(y);
    float* drow = target.depth.ptr<float>(y);
    for (int x = m.boxX0; x <= m.boxX1; ++x) {
      const int id = idrow[x];
      if (id < 0) continue;
      ++covered;
      const Prim& p = m.prims[static_cast<size_t>(id)];
      const float iz = izAt(p, x, y);
      drow[x] = 1.0f / iz;
      mrow[x] = 255;
      if (!shade && !mesh.triangleLabels.empty()) {
        crow[x] = bg;
        lrow[x] = mesh.triangleLabels[static_cast<size_t>(p.tri)];
        continue;
      }
      const int64_t PX = int64_t(x) * kSub, PY = int64_t(y) * kSub;
      const double l0 =
          static_cast<double>(edgeAt(p.X[1], p.Y[1], p.X[2], p.Y[2], PX, PY)) * p.invArea;
      const double l1 =
          static_cast<double>(edgeAt(p.X[2], p.Y[2], p.X[0], p.Y[0], PX, PY)) * p.invArea;
      const double l2 = 1.0 - l0 - l1;
      // Perspective-correct weights of the prim's vertices.
      double w0 = l0 * p.iz[0], w1 = l1 * p.iz[1], w2 = l2 * p.iz[2];
      const double ws = w0 + w1 + w2;
      w0 /= ws;
      w1 /= ws;
      w2 /= ws;
      // Weights of the source triangle's corners.
      float b[3];
      if (p.clip < 0) {
        b[p.corner[0]] = static_cast<float>(w0);
        b[p.corner[1]] = static_cast<float>(w1);
        b[p.corner[2]] = static_cast<float>(w2);
      } else {
        const Eigen::Vector3f* cb = &m.clipBary[static_cast<size_t>(p.clip)];
        const Eigen::Vector3f bb = cb[0] * static_cast<float>(w0) + cb[1] * static_cast<float>(w1) +
                                   cb[2] * static_cast<float>(w2);
        b[0] = bb[0];
        b[1] = bb[1];
        b[2] = bb[2];
      }
      const Eigen::Vector3i& tri = mesh.triangles[static_cast<size_t>(p.tri)];
      const size_t v0 = static_cast<size_t>(tri[0]), v1 = static_cast<size_t>(tri[1]),
                   v2 = static_cast<size_t>(tri[2]);
      if (!mesh.triangleLabels.empty()) {
        lrow[x] = mesh.triangleLabels[static_cast<size_t>(p.tri)];
      } else if (!mesh.vertexLabels.empty()) {
        const int best = (b[0] >= b[1] && b[0] >= b[2]) ? 0 : (b[1] >= b[2] ? 1 : 2);
        lrow[x] = mesh.vertexLabels[static_cast<size_t>(tri[best])];
      } else {
        lrow[x] = 1;
      }
      if (!shade) {
        crow[x] = bg;
        continue;
      }
      // Albedo.
      cv::Vec3f albedo = defaultAlbedo;
      const int tex = useTexture0 ? 0
                      : mesh.triangleTexture.empty()
                          ? -1
                          : mesh.triangleTexture[static_cast<size_t>(p.tri)];
      if (tex >= 0) {
        const Eigen::Vector2f uv = mesh.uvs[v0] * b[0] + mesh.uvs[v1] * b[1] + mesh.uvs[v2] * b[2];
        albedo =
            sampleBilinear(mesh.textures[static_cast<size_t>(tex)], uv.x(), uv.y(), options.wrap);
      } else if (hasColours) {
        const cv::Vec3b& c0 = mesh.vertexColours[v0];
        const cv::Vec3b& c1 = mesh.vertexColours[v1];
        const cv::Vec3b& c2 = mesh.vertexColours[v2];
        for (int c = 0; c < 3; ++c) {
          albedo[c] = static_cast<float>(c0[c]) * b[0] + static_cast<float>(c1[c]) * b[1] +
                      static_cast<float>(c2[c]) * b[2];
        }
      }
      // Lambert + ambient.
      Eigen::Vector3f n = (*normals)[v0] * b[0] + (*normals)[v1] * b[1] + (*normals)[v2] * b[2];
      const float len = n.norm();
      float lit = options.ambient;
      if (len > 0.0f) {
        float nl = n.dot(light) / len;
        if (p.backFacing) nl = -nl;
        if (nl > 0.0f) lit += options.diffuse * nl;
      }
      crow[x] =
          cv::Vec3b(toByte(albedo[0] * lit), toByte(albedo[1] * lit), toByte(albedo[2] * lit));
    }
  }
  stats_.coveredPixels = covered;

  // Scene-side realism (backdrop) in the ideal canvas.
  const RealismOptions& r = options.realism;
  if (shade && (r.unevenBackdrop > 0.0 || r.contactShadow > 0.0)) {
    internal::ViewGeometry view;
    view.K = K;
    view.K(0, 2) -= ox;
    view.K(1, 2) -= oy;
    view.camera = &camera;
    internal::shadeBackground(mesh, view, options, m.ids, target.colour, m.realism);
  }
  if (distorted) {
    // Background outside the canvas cannot occur (the canvas holds the whole frame); the
    // border value covers the clamped, extreme-distortion case.
    if (shade) {
      cv::remap(m.canvas.colour, out->colour, m.mapX, m.mapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                cv::Scalar(bg[0], bg[1], bg[2]));
    } else {
      out->colour.create(camera.height, camera.width, CV_8UC3);
      out->colour.setTo(cv::Scalar(bg[0], bg[1], bg[2]));
    }
    cv::remap(m.canvas.mask, out->mask, m.mapX, m.mapY, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    cv::remap(m.canvas.labels, out->labels, m.mapX, m.mapY, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
              0);
    cv::remap(m.canvas.depth, out->depth, m.mapX, m.mapY, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
              0);
  }
  if (shade && (r.spillStrength > 0.0 || r.blur || r.noiseSigma > 0.0)) {
    internal::applySensorEffects(camera, options, out->mask, out->colour, m.realism);
  }
  return Status::ok();
}

Status RenderOptions::validate() const {
  if (!(nearPlane > 0.0))
    return invalidArgument(str("render: nearPlane ", nearPlane, " must be > 0"));
  if (!lightDirection.allFinite() || lightDirection.norm() == 0.0f) {
    return invalidArgument("render: lightDirection must be a non-zero vector");
  }
  if (!(ambient >= 0.0f) || !(diffuse >= 0.0f)) {
    return invalidArgument("render: ambient and diffuse must be >= 0");
  }
  return realism.validate();
}

Result<RenderOutput> renderView(const RenderMesh& mesh, const Camera& camera,
                                const RenderOptions& options) {
  Renderer r;
  RenderOutput out;
  MC_RETURN_IF_ERROR(r.render(mesh, camera, options, &out));
  return out;
}

}  // namespace modelcap
