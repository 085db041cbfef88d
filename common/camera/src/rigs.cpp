#include "modelcap/camera/rigs.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>

#include "modelcap/core/strings.hpp"

namespace modelcap {

Status RigOptions::validate() const {
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    return invalidArgument(str("rig: image size ", width, "x", height, " out of range"));
  }
  if (!(distance > 0.1)) return invalidArgument(str("rig: distance ", distance, " m too small"));
  if (!(verticalCoverage > 0.0)) return invalidArgument("rig: verticalCoverage must be > 0");
  if (dist.size() != 0 && dist.size() != 4 && dist.size() != 5 && dist.size() != 8) {
    return invalidArgument("rig: distortion must have 0, 4, 5 or 8 coefficients");
  }
  return Status::ok();
}

double rigFocalPx(const RigOptions& o) {
  return (o.height * 0.5) * o.distance / (o.verticalCoverage * 0.5);
}

std::vector<Camera> ring(int n, const RigOptions& o) {
  const Status st = o.validate();
  MC_CHECK(st.isOk(), st.message());
  MC_CHECK(n >= 1, "ring: need at least one camera");
  std::vector<Camera> cams;
  cams.reserve(static_cast<size_t>(n));
  const double f = rigFocalPx(o);
  for (int i = 0; i < n; ++i) {
    // Exact quarter turns for n = 4 (no 6e-17 leftovers from cos(pi/2)).
    double s = 0.0, c = 1.0;
    if ((4 * i) % n == 0) {
      const int q = (4 * i) / n;
      const double sq[4] = {0, 1, 0, -1}, cq[4] = {1, 0, -1, 0};
      s = sq[q % 4];
      c = cq[q % 4];
    } else {
      const double a = 2.0 * std::numbers::pi * i / n;
      s = std::sin(a);
      c = std::cos(a);
    }
    const Eigen::Vector3d eye(o.distance * s, o.aimHeight, o.distance * c);
    const Eigen::Vector3d target(0.0, o.aimHeight, 0.0);
    char name[16];
    std::snprintf(name, sizeof name, "cam%02d", i);
    Camera cam = Camera::lookAt(name, o.width, o.height, f, eye, target);
    cam.dist = o.dist;
    cams.push_back(std::move(cam));
  }
  return cams;
}

std::vector<Camera> orthogonal4(const RigOptions& o) {
  std::vector<Camera> cams = ring(4, o);
  const char* names[4] = {"front", "left", "back", "right"};
  for (int i = 0; i < 4; ++i) cams[static_cast<size_t>(i)].name = names[i];
  return cams;
}

}  // namespace modelcap
