// Rigid-body motion in twist coordinates (paper §3.1, eq. 7-8 and 12; Murray, Li & Sastry ch. 2).
//
// A twist is the 6-vector xi = [v, w] (v first, as in the paper). Its matrix form is
//   hat(xi) = [ hat(w) v ; 0 0 ],
// and the rigid transform it generates is g = exp(hat(xi)). For a revolute joint w is a unit
// axis, v = -w x q for a point q on the axis, and exp(hat(xi) * theta) rotates by theta about it.
// Transforms are named by frames: world_T_segment maps segment coordinates into world ones.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace modelcap {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// hat(w) * x == w.cross(x).
Eigen::Matrix3d hat(const Eigen::Vector3d& w);
// Inverse of hat for a skew-symmetric matrix (uses the antisymmetric part).
Eigen::Vector3d vee(const Eigen::Matrix3d& w_hat);

// A twist [v, w]: linear part v (metres, or metres per unit of theta), angular part w (radians).
struct Twist {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d w = Eigen::Vector3d::Zero();

  Twist() = default;
  Twist(const Eigen::Vector3d& v_, const Eigen::Vector3d& w_) : v(v_), w(w_) {}
  static Twist fromVector(const Vector6d& xi);
  // Twist of a revolute joint with unit axis `axis` through point `point` (v = -axis x point).
  static Twist revolute(const Eigen::Vector3d& axis, const Eigen::Vector3d& point);

  Vector6d vector() const;
  Eigen::Matrix4d hat() const;
  static Twist vee(const Eigen::Matrix4d& xi_hat);
  Twist operator*(double s) const { return {v * s, w * s}; }
  Twist operator+(const Twist& o) const { return {v + o.v, w + o.w}; }
  // Velocity hat(xi) * x of a point x (eq. 9 without theta-dot).
  Eigen::Vector3d velocityAt(const Eigen::Vector3d& x) const { return w.cross(x) + v; }
};

// A rigid transform x' = R x + t.
class SE3 {
 public:
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  SE3() = default;
  SE3(const Eigen::Matrix3d& r, const Eigen::Vector3d& tr) : R(r), t(tr) {}
  static SE3 identity() { return {}; }
  static SE3 translation(const Eigen::Vector3d& tr) { return {Eigen::Matrix3d::Identity(), tr}; }
  static SE3 rotation(const Eigen::Matrix3d& r) { return {r, Eigen::Vector3d::Zero()}; }
  static SE3 fromIsometry(const Eigen::Isometry3d& iso) { return {iso.linear(), iso.translation()}; }
  static SE3 fromMatrix(const Eigen::Matrix4d& m) { return {m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>()}; }

  SE3 operator*(const SE3& o) const { return {R * o.R, R * o.t + t}; }
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return R * x + t; }
  SE3 inverse() const { return {R.transpose(), -(R.transpose() * t)}; }
  Eigen::Matrix4d matrix() const;
  Eigen::Isometry3d isometry() const;
  bool isApprox(const SE3& o, double tol = 1e-9) const;
};

// Rodrigues: exp(hat(w)) for a rotation vector w (angle |w|), stable as |w| -> 0.
Eigen::Matrix3d expSO3(const Eigen::Vector3d& w);
// Rotation vector of R with angle in [0, pi]; stable at 0 and near pi.
Eigen::Vector3d logSO3(const Eigen::Matrix3d& R);

// exp(hat(xi)) in closed form (eq. 8 written for a non-unit w, so it also covers the root twist
// g0 = exp(hat(xi0)) whose |w| is the angle): R = I + A hat(w) + B hat(w)^2,
// t = (I + B hat(w) + C hat(w)^2) v with A = sin(t)/t, B = (1-cos t)/t^2, C = (t-sin t)/t^3,
// t = |w|; series are used where the closed forms would cancel. For unit w and angle theta
// this is exactly eq. 8.
SE3 expSE3(const Twist& xi);
// Inverse of expSE3 with |w| in [0, pi].
Twist logSE3(const SE3& g);
// Fast exp for a revolute joint: rotation by theta about unit `axis` through `point`.
SE3 expRevolute(const Eigen::Vector3d& axis, const Eigen::Vector3d& point, double theta);

// Adjoint Ad_g = [R hat(t)R ; 0 R] (eq. 12), acting on [v, w]: Ad_g xi is the twist xi seen
// after moving its frame by g, so that g exp(hat(xi)) g^-1 = exp(hat(Ad_g xi)).
Matrix6d adjoint(const SE3& g);
Twist adjoint(const SE3& g, const Twist& xi);

// Minimal rotation taking unit-ish vector `from` onto `to` (identity for a zero vector).
Eigen::Matrix3d rotationBetween(const Eigen::Vector3d& from, const Eigen::Vector3d& to);

}  // namespace modelcap
