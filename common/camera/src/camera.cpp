#include "modelcap/camera/camera.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>

#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

// Distortion coefficients padded to the 8-term rational model (k1 k2 p1 p2 k3 k4 k5 k6).
struct Coeffs {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0, k4 = 0, k5 = 0, k6 = 0;
};

Coeffs coeffsOf(const Eigen::VectorXd& d) {
  Coeffs c;
  double* out[8] = {&c.k1, &c.k2, &c.p1, &c.p2, &c.k3, &c.k4, &c.k5, &c.k6};
  for (Eigen::Index i = 0; i < d.size() && i < 8; ++i) *out[i] = d[i];
  return c;
}

// Distorts normalised coordinates; optionally returns the 2x2 Jacobian.
Eigen::Vector2d distortWith(const Coeffs& c, const Eigen::Vector2d& p, Eigen::Matrix2d* jac) {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double num = 1.0 + c.k1 * r2 + c.k2 * r4 + c.k3 * r6;
  const double den = 1.0 + c.k4 * r2 + c.k5 * r4 + c.k6 * r6;
  const double radial = num / den;
  const double xd = x * radial + 2.0 * c.p1 * x * y + c.p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + c.p1 * (r2 + 2.0 * y * y) + 2.0 * c.p2 * x * y;
  if (jac) {
    const double dnum = c.k1 + 2.0 * c.k2 * r2 + 3.0 * c.k3 * r4;
    const double dden = c.k4 + 2.0 * c.k5 * r2 + 3.0 * c.k6 * r4;
    const double dRad = (dnum * den - num * dden) / (den * den);  // d radial / d r2
    (*jac)(0, 0) = radial + 2.0 * x * x * dRad + 2.0 * c.p1 * y + 6.0 * c.p2 * x;
    (*jac)(0, 1) = 2.0 * x * y * dRad + 2.0 * c.p1 * x + 2.0 * c.p2 * y;
    (*jac)(1, 0) = 2.0 * x * y * dRad + 2.0 * c.p1 * x + 2.0 * c.p2 * y;
    (*jac)(1, 1) = radial + 2.0 * y * y * dRad + 6.0 * c.p1 * y + 2.0 * c.p2 * x;
  }
  return {xd, yd};
}

bool allFinite(const Eigen::MatrixXd& m) {
  return m.allFinite();
}

}  // namespace

Eigen::Matrix<double, 3, 4> Camera::projectionMatrix() const {
  Eigen::Matrix<double, 3, 4> rt;
  rt.leftCols<3>() = R;
  rt.col(3) = t;
  return K * rt;
}

bool Camera::hasDistortion() const {
  for (Eigen::Index i = 0; i < dist.size(); ++i) {
    if (dist[i] != 0.0) return true;
  }
  return false;
}

Camera::Projection Camera::projectIdeal(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d c = toCamera(world);
  Projection p;
  p.depth = c.z();
  p.inFront = c.z() > 0.0;
  const Eigen::Vector3d h = K * c;
  p.pixel = h.head<2>() / h.z();
  return p;
}

Camera::Projection Camera::project(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d c = toCamera(world);
  Projection p;
  p.depth = c.z();
  p.inFront = c.z() > 0.0;
  const Eigen::Vector2d xn = distortNormalized(c.head<2>() / c.z());
  p.pixel = (K * Eigen::Vector3d(xn.x(), xn.y(), 1.0)).head<2>();
  return p;
}

Eigen::Vector2d Camera::distortNormalized(const Eigen::Vector2d& xn) const {
  if (!hasDistortion()) return xn;
  return distortWith(coeffsOf(dist), xn, nullptr);
}

Eigen::Vector2d Camera::undistortNormalized(const Eigen::Vector2d& xd, bool* converged) const {
  if (converged) *converged = true;
  if (!hasDistortion()) return xd;
  const Coeffs c = coeffsOf(dist);
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 50; ++it) {
    Eigen::Matrix2d J;
    const Eigen::Vector2d r = distortWith(c, x, &J) - xd;
    if (r.squaredNorm() < 1e-28) return x;
    const double det = J.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) break;
    x -= J.inverse() * r;
  }
  const bool ok = (distortWith(c, x, nullptr) - xd).norm() < 1e-9;
  if (converged) *converged = ok;
  return x;
}

Eigen::Vector2d Camera::pixelToNormalized(const Eigen::Vector2d& pixel) const {
  const double fu = K(0, 0), fv = K(1, 1), s = K(0, 1), ou = K(0, 2), ov = K(1, 2);
  const double yd = (pixel.y() - ov) / fv;
  const double xd = (pixel.x() - ou - s * yd) / fu;
  return undistortNormalized({xd, yd});
}

Eigen::Vector2d Camera::undistortPixel(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d xn = pixelToNormalized(pixel);
  return (K * Eigen::Vector3d(xn.x(), xn.y(), 1.0)).head<2>();
}

Eigen::Vector2d Camera::distortPixel(const Eigen::Vector2d& idealPixel) const {
  const double fu = K(0, 0), fv = K(1, 1), s = K(0, 1), ou = K(0, 2), ov = K(1, 2);
  const double y = (idealPixel.y() - ov) / fv;
  const double x = (idealPixel.x() - ou - s * y) / fu;
  const Eigen::Vector2d xd = distortNormalized({x, y});
  return (K * Eigen::Vector3d(xd.x(), xd.y(), 1.0)).head<2>();
}

Camera::Ray Camera::ray(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d xn = pixelToNormalized(pixel);
  return {centre(), (R.transpose() * Eigen::Vector3d(xn.x(), xn.y(), 1.0)).normalized()};
}

Status Camera::validate() const {
  const std::string who = str("camera '", name, "'");
  if (name.empty()) return invalidArgument("camera has an empty name");
  if (width <= 0 || height <= 0) {
    return invalidArgument(str(who, ": image size ", width, "x", height, " is not positive"));
  }
  if (!allFinite(K)) return invalidArgument(str(who, ": K has a non-finite entry"));
  if (!(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) {
    return invalidArgument(
        str(who, ": K focal lengths must be positive (fu=", K(0, 0), ", fv=", K(1, 1), ")"));
  }
  if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    return invalidArgument(str(who, ": K must be upper triangular with K(2,2) = 1"));
  }
  if (dist.size() != 0 && dist.size() != 4 && dist.size() != 5 && dist.size() != 8) {
    return invalidArgument(
        str(who, ": distortion has ", dist.size(), " coefficients (expected 0, 4, 5 or 8)"));
  }
  if (!allFinite(dist)) return invalidArgument(str(who, ": distortion has a non-finite entry"));
  if (!allFinite(R)) return invalidArgument(str(who, ": R has a non-finite entry"));
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (orth > kRotationTolerance || std::abs(det - 1.0) > kRotationTolerance) {
    return invalidArgument(
        str(who, ": R is not a rotation (|R^T R - I| = ", orth, ", det = ", det, ")"));
  }
  if (!allFinite(t)) return invalidArgument(str(who, ": t has a non-finite entry"));
  return Status::ok();
}

Camera Camera::lookAt(std::string name, int width, int height, double focalPx,
                      const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                      const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();  // forward
  const Eigen::Vector3d x = z.cross(up).normalized();     // image right (camera +x)
  const Eigen::Vector3d y = z.cross(x);                   // image down (camera +y)
  MC_CHECK(x.allFinite() && x.norm() > 0.5, "lookAt: up is parallel to the view direction");
  Camera cam;
  cam.name = std::move(name);
  cam.width = width;
  cam.height = height;
  cam.K << focalPx, 0.0, (width - 1) * 0.5, 0.0, focalPx, (height - 1) * 0.5, 0.0, 0.0, 1.0;
  cam.R.row(0) = x.transpose();
  cam.R.row(1) = y.transpose();
  cam.R.row(2) = z.transpose();
  cam.t = -cam.R * eye;
  return cam;
}

}  // namespace modelcap
