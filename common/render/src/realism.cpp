#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "internal.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

bool RealismOptions::enabled() const {
  return noiseSigma > 0 || unevenBackdrop > 0 || spillStrength > 0 || contactShadow > 0 || blur;
}

Status RealismOptions::validate() const {
  if (!(noiseSigma >= 0 && noiseSigma <= 64))
    return invalidArgument("realism: noiseSigma not in [0, 64]");
  if (!(unevenBackdrop >= 0 && unevenBackdrop <= 0.9)) {
    return invalidArgument("realism: unevenBackdrop not in [0, 0.9]");
  }
  if (!(spillStrength >= 0 && spillStrength <= 1))
    return invalidArgument("realism: spillStrength not in [0, 1]");
  if (!(spillWidthPx > 0)) return invalidArgument("realism: spillWidthPx must be > 0");
  if (!(contactShadow >= 0 && contactShadow <= 1))
    return invalidArgument("realism: contactShadow not in [0, 1]");
  if (!(contactShadowRadius > 0))
    return invalidArgument("realism: contactShadowRadius must be > 0");
  if (!std::isfinite(floorY)) return invalidArgument("realism: floorY not finite");
  return Status::ok();
}

RealismOptions RealismOptions::clean() {
  return {};
}

RealismOptions RealismOptions::studio(uint64_t seed) {
  RealismOptions r;
  r.seed = seed;
  r.noiseSigma = 2.0;
  r.unevenBackdrop = 0.08;
  r.spillStrength = 0.25;
  r.spillWidthPx = 2.5;
  r.contactShadow = 0.35;
  r.contactShadowRadius = 0.12;
  r.blur = true;
  return r;
}

RealismOptions RealismOptions::harsh(uint64_t seed) {
  RealismOptions r;
  r.seed = seed;
  r.noiseSigma = 6.0;
  r.unevenBackdrop = 0.25;
  r.spillStrength = 0.5;
  r.spillWidthPx = 4.0;
  r.contactShadow = 0.6;
  r.contactShadowRadius = 0.2;
  r.blur = true;
  return r;
}

Result<RealismOptions> RealismOptions::preset(std::string_view name, uint64_t seed) {
  if (name == "clean") return clean();
  if (name == "studio") return studio(seed);
  if (name == "harsh") return harsh(seed);
  return invalidArgument(str("realism: unknown preset '", name, "' (clean, studio, harsh)"));
}

namespace internal {

uint64_t viewSeed(uint64_t seed, const std::string& cameraName) {
  return fnv1a64(cameraName, seed * 0x9E3779B97F4A7C15ULL + 0xcbf29ce484222325ULL);
}

namespace {

// Soft map of where the subject touches the floor: a grid on the floor plane, 1 under the
// feet fading to 0 over contactShadowRadius.
struct FloorShadow {
  cv::Mat grid;  // CV_32F in [0, 1]
  double x0 = 0, z0 = 0, cell = 0;
  bool empty() const { return grid.empty(); }
  float at(double x, double z) const {
    const double gx = (x - x0) / cell, gz = (z - z0) / cell;
    if (gx < 0 || gz < 0 || gx >= grid.cols - 1 || gz >= grid.rows - 1) return 0.0f;
    const int ix = static_cast<int>(gx), iz = static_cast<int>(gz);
    const float ax = static_cast<float>(gx - ix), az = static_cast<float>(gz - iz);
    const float* r0 = grid.ptr<float>(iz);
    const float* r1 = grid.ptr<float>(iz + 1);
    return (r0[ix] * (1 - ax) + r0[ix + 1] * ax) * (1 - az) +
           (r1[ix] * (1 - ax) + r1[ix + 1] * ax) * az;
  }
};

FloorShadow buildFloorShadow(const RenderMesh& mesh, const RealismOptions& r) {
  FloorShadow s;
  const double band = 0.1;  // vertices up to 10 cm above the floor cast the contact shadow
  double minX = 1e30, maxX = -1e30, minZ = 1e30, maxZ = -1e30;
  for (const auto& p : mesh.positions) {
    if (p.y() > r.floorY + band) continue;
    minX = std::min(minX, double(p.x()));
    maxX = std::max(maxX, double(p.x()));
    minZ = std::min(minZ, double(p.z()));
    maxZ = std::max(maxZ, double(p.z()));
  }
  if (minX > maxX) return s;
  s.cell = r.contactShadowRadius / 8.0;
  const double pad = 3.0 * r.contactShadowRadius;
  s.x0 = minX - pad;
  s.z0 = minZ - pad;
  const int cols = std::min(2048, static_cast<int>((maxX - minX + 2 * pad) / s.cell) + 2);
  const int rows = std::min(2048, static_cast<int>((maxZ - minZ + 2 * pad) / s.cell) + 2);
  s.grid = cv::Mat::zeros(rows, cols, CV_32F);
  for (const auto& p : mesh.positions) {
    if (p.y() > r.floorY + band) continue;
    const int gx = std::clamp(static_cast<int>((p.x() - s.x0) / s.cell + 0.5), 0, cols - 1);
    const int gz = std::clamp(static_cast<int>((p.z() - s.z0) / s.cell + 0.5), 0, rows - 1);
    const double h = std::max(0.0, double(p.y()) - r.floorY);
    s.grid.at<float>(gz, gx) += static_cast<float>(1.0 - h / band);
  }
  // Fill the footprint, then soften it.
  cv::Mat solid;
  cv::threshold(s.grid, solid, 0.0, 1.0, cv::THRESH_BINARY);
  cv::dilate(solid, solid, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
  cv::GaussianBlur(solid, s.grid, cv::Size(0, 0), 4.0);
  double vmax = 0;
  cv::minMaxLoc(s.grid, nullptr, &vmax);
  if (vmax > 0) s.grid *= 1.0 / vmax;
  return s;
}

}  // namespace

void shadeBackground(const RenderMesh& mesh, const ViewGeometry& view, const RenderOptions& o,
                     const cv::Mat& ids, cv::Mat& colour, RealismScratch& scratch) {
  const RealismOptions& r = o.realism;
  const int w = colour.cols, h = colour.rows;
  cv::Mat& uneven = scratch.uneven;
  if (r.unevenBackdrop > 0) {
    cv::RNG rng(viewSeed(r.seed, view.camera->name));
    cv::Mat coarse(4, 5, CV_32F);
    rng.fill(coarse, cv::RNG::UNIFORM, -1.0, 1.0);
    cv::resize(coarse, uneven, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  }
  FloorShadow shadow;
  if (r.contactShadow > 0) shadow = buildFloorShadow(mesh, r);
  const Camera& cam = *view.camera;
  const Eigen::Vector3d C = cam.centre();
  const Eigen::Matrix3d Rt = cam.R.transpose();
  const Eigen::Matrix3d Kinv = view.K.inverse();
  const cv::Vec3b bg = o.background;
  for (int y = 0; y < h; ++y) {
    const int32_t* idrow = ids.ptr<int32_t>(y);
    cv::Vec3b* crow = colour.ptr<cv::Vec3b>(y);
    const float* urow = r.unevenBackdrop <= 0 ? nullptr : uneven.ptr<float>(y);
    const Eigen::Vector3d rowDir = Rt * (Kinv * Eigen::Vector3d(0, y, 1));
    const Eigen::Vector3d dx = Rt * Kinv.col(0);
    for (int x = 0; x < w; ++x) {
      if (idrow[x] >= 0) continue;
      double f = 1.0;
      if (urow) f *= 1.0 + r.unevenBackdrop * urow[x];
      if (!shadow.empty()) {
        const Eigen::Vector3d d = rowDir + dx * x;
        if (d.y() < 0 && C.y() > r.floorY) {
          const double s = (r.floorY - C.y()) / d.y();
          f *= 1.0 - r.contactShadow * shadow.at(C.x() + s * d.x(), C.z() + s * d.z());
        }
      }
      crow[x] =
          cv::Vec3b(cv::saturate_cast<uint8_t>(bg[0] * f), cv::saturate_cast<uint8_t>(bg[1] * f),
                    cv::saturate_cast<uint8_t>(bg[2] * f));
    }
  }
}

void applySensorEffects(const Camera& camera, const RenderOptions& o, const cv::Mat& mask,
                        cv::Mat& colour, RealismScratch& scratch) {
  const RealismOptions& r = o.realism;
  if (r.spillStrength > 0) {
    cv::Mat& dist = scratch.dist;
    cv::distanceTransform(mask, dist, cv::DIST_L2, 3);
    const cv::Vec3f bg(o.background[0], o.background[1], o.background[2]);
    for (int y = 0; y < colour.rows; ++y) {
      const float* drow = dist.ptr<float>(y);
      cv::Vec3b* crow = colour.ptr<cv::Vec3b>(y);
      for (int x = 0; x < colour.cols; ++x) {
        if (drow[x] <= 0.0f) continue;
        const float wgt = static_cast<float>(
            r.spillStrength * std::exp(-(static_cast<double>(drow[x]) - 1.0) / r.spillWidthPx));
        if (wgt < 1.0f / 512.0f) continue;
        for (int c = 0; c < 3; ++c) {
          crow[x][c] = cv::saturate_cast<uint8_t>(crow[x][c] * (1.0f - wgt) + bg[c] * wgt);
        }
      }
    }
  }
  if (r.blur) cv::GaussianBlur(colour, colour, cv::Size(3, 3), 0.0, 0.0, cv::BORDER_REPLICATE);
  if (r.noiseSigma > 0) {
    cv::RNG rng(viewSeed(r.seed, camera.name) ^ 0x5DEECE66DULL);
    cv::Mat& noise = scratch.noise;
    noise.create(colour.rows, colour.cols * 3, CV_32F);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, r.noiseSigma);
    for (int y = 0; y < colour.rows; ++y) {
      uint8_t* c = colour.ptr<uint8_t>(y);
      const float* n = noise.ptr<float>(y);
      for (int i = 0; i < colour.cols * 3; ++i) c[i] = cv::saturate_cast<uint8_t>(c[i] + n[i]);
    }
  }
}

}  // namespace internal
}  // namespace modelcap
