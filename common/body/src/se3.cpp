#include "modelcap/body/se3.hpp"

#include <algorithm>
#include <cmath>

namespace modelcap {
namespace {

constexpr double kSmallAngle = 1e-4;  // below it A and B use their Taylor series

// A = sin t / t, B = (1 - cos t) / t^2, C = (t - sin t) / t^3, written to avoid cancellation:
// B through sin^2(t/2), C by its series below 0.1 rad.
void expCoefficients(double theta, double* a, double* b, double* c) {
  const double t2 = theta * theta;
  if (theta < kSmallAngle) {
    *a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
    *b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
  } else {
    const double h = std::sin(0.5 * theta);
    *a = std::sin(theta) / theta;
    *b = 2.0 * h * h / t2;
  }
  if (theta < 0.1) {
    *c = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362880.0;
  } else {
    *c = (theta - std::sin(theta)) / (t2 * theta);
  }
}

}  // namespace

Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d m;
  m << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return m;
}

Eigen::Vector3d vee(const Eigen::Matrix3d& m) {
  return 0.5 * Eigen::Vector3d(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1));
}

Twist Twist::fromVector(const Vector6d& xi) { return {xi.head<3>(), xi.tail<3>()}; }

Twist Twist::revolute(const Eigen::Vector3d& axis, const Eigen::Vector3d& point) {
  return {-axis.cross(point), axis};
}

Vector6d Twist::vector() const {
  Vector6d xi;
  xi << v, w;
  return xi;
}

Eigen::Matrix4d Twist::hat() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m.topLeftCorner<3, 3>() = modelcap::hat(w);
  m.topRightCorner<3, 1>() = v;
  return m;
}

Twist Twist::vee(const Eigen::Matrix4d& m) {
  return {m.topRightCorner<3, 1>(), modelcap::vee(m.topLeftCorner<3, 3>())};
}

Eigen::Matrix4d SE3::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = R;
  m.topRightCorner<3, 1>() = t;
  return m;
}

Eigen::Isometry3d SE3::isometry() const {
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = R;
  iso.translation() = t;
  return iso;
}

bool SE3::isApprox(const SE3& o, double tol) const {
  return (R - o.R).cwiseAbs().maxCoeff() <= tol && (t - o.t).cwiseAbs().maxCoeff() <= tol;
}

Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  double a, b, c;
  expCoefficients(w.norm(), &a, &b, &c);
  const Eigen::Matrix3d W = hat(w);
  return Eigen::Matrix3d::Identity() + a * W + b * W * W;
}

Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  const double cosTheta = std::clamp((R.trace() - 1.0) * 0.5, -1.0, 1.0);
  const Eigen::Vector3d axial = vee(R);  // = sin(theta) * axis, sin(theta) >= 0
  const double theta = std::atan2(axial.norm(), cosTheta);
  if (theta < kSmallAngle) {
    return axial * (1.0 + theta * theta / 6.0);
  }
  if (theta < M_PI - 1e-3) {
    return axial * (theta / std::sin(theta));
  }
  // Near pi sin(theta) vanishes: read the axis from the symmetric part,
  // (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) axis axis^T, and its sign from `axial`.
  const Eigen::Matrix3d S = 0.5 * (R + R.transpose()) - cosTheta * Eigen::Matrix3d::Identity();
  int k = 0;
  S.diagonal().maxCoeff(&k);
  Eigen::Vector3d axis = S.col(k) / std::sqrt(std::max(S(k, k), 1e-300) * (1.0 - cosTheta));
  axis.normalize();
  if (axis.dot(axial) < 0.0) axis = -axis;
  return axis * theta;
}

SE3 expSE3(const Twist& xi) {
  double a, b, c;
  expCoefficients(xi.w.norm(), &a, &b, &c);
  const Eigen::Matrix3d W = hat(xi.w);
  const Eigen::Matrix3d W2 = W * W;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  return {I + a * W + b * W2, (I + b * W + c * W2) * xi.v};
}

Twist logSE3(const SE3& g) {
  const Eigen::Vector3d w = logSO3(g.R);
  const double theta = w.norm();
  double a, b, c;
  expCoefficients(theta, &a, &b, &c);
  // V^-1 = I - hat(w)/2 + d hat(w)^2 with d = (1 - A / (2B)) / theta^2.
  double d;
  if (theta < 0.1) {
    const double t2 = theta * theta;
    d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0 + t2 * t2 * t2 / 1209600.0;
  } else {
    d = (1.0 - a / (2.0 * b)) / (theta * theta);
  }
  const Eigen::Matrix3d W = hat(w);
  const Eigen::Matrix3d Vinv = Eigen::Matrix3d::Identity() - 0.5 * W + d * W * W;
  return {Vinv * g.t, w};
}

SE3 expRevolute(const Eigen::Vector3d& axis, const Eigen::Vector3d& point, double theta) {
  // Rodrigues with a unit axis; t = (I - R) q for the axis through q.
  const double s = std::sin(theta), c = 1.0 - std::cos(theta);
  const Eigen::Matrix3d W = hat(axis);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity() + s * W + c * W * W;
  return {R, point - R * point};
}

Matrix6d adjoint(const SE3& g) {
  Matrix6d ad = Matrix6d::Zero();
  ad.topLeftCorner<3, 3>() = g.R;
  ad.topRightCorner<3, 3>() = hat(g.t) * g.R;
  ad.bottomRightCorner<3, 3>() = g.R;
  return ad;
}

Twist adjoint(const SE3& g, const Twist& xi) {
  const Eigen::Vector3d w = g.R * xi.w;
  return {g.R * xi.v + g.t.cross(w), w};
}

Eigen::Matrix3d rotationBetween(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  if (from.norm() < 1e-12 || to.norm() < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix();
}

}  // namespace modelcap
