// Product-of-exponentials kinematics of the H-Anim skeleton (paper §3.1, eq. 9-14).
//
// Every revolute degree of freedom i has a twist xi_i = [-w_i x q_i, w_i] with unit axis w_i
// (world coordinates, rest pose) through its joint centre q_i. A point x^o of segment k in rest
// world coordinates moves to (eq. 10)
//   x^w = g0 * exp(hat(xi_a) th_a) * ... * exp(hat(xi_k) th_k) * x^o,
// the product running over the DOFs from the root down to segment k. g0 is the root transform:
// the rigid motion applied to the whole rest skeleton (Pose::root, "world_T_rest"); it is a
// general twist g0 = exp(hat(xi0)).
//
// Jacobian (eq. 13-14) of a world point x on segment k with respect to
//   phi = [dv (3), dw (3), dtheta_1..n]:
//   the root twist increment is applied on the left, g0 <- exp(hat(d xi)) g0, so its columns are
//   [I, -hat(x)] (eq. 13: dx = hat(d xi) x); angle column i is hat(xi_i') x with the adjoint
//   twist xi_i' = Ad_(g0 g_1 .. g_(i-1)) xi_i (eq. 11-12), and is zero for DOFs that are not
//   ancestors of k. (The paper writes g0(t+dt) = e^xi e^dxi but then uses the spatial form
//   dx = hat(d xi) x^w; we use the spatial form consistently.)
//
// Degree-of-freedom sets (angles in radians; signs are the same on both sides of the body):
//   kPaper21 (6 + 15 = 21, the paper's Fig. 7 model):
//     root 6 (twist), vl5 flexion/lateral/rotation (3),
//     per arm: shoulder abduction, shoulder flexion, elbow flexion (3),
//     per leg: hip flexion, hip abduction, knee flexion (3).
//   kFull (6 + 35 = 41):
//     vl5, vc4, skullbase: flexion, lateral, rotation (3 each);
//     shoulders: abduction, flexion, rotation (3); elbows: flexion, pronation (2);
//     wrists: flexion, abduction (2); hips: flexion, abduction, rotation (3); knees: flexion (1);
//     ankles: flexion (dorsiflexion), inversion (2).
// Axes in the joint's anatomical frame (x left, y up the segment, z forward; right side mirrored
// by (x, y, z) -> (x, -y, -z)):
//   spine/neck  flexion +x (bend forward), lateral -z (bend to the figure's left),
//               rotation +y (turn to the left);
//   shoulder/hip flexion -x (limb forward), abduction +z left / -z right (limb away from the
//               midline), rotation -y left / +y right (internal rotation);
//   elbow flexion -x, pronation -y left / +y right; wrist flexion -x, abduction +z / -z;
//   knee flexion +x (shank backward); ankle flexion -x (toes up), inversion -z left / +z right.
// DOF names are "<joint>.<axis>", e.g. "l_shoulder.abduction". Angles are relative to the rest
// pose; `restOffset` is the anatomical angle of the rest pose itself (e.g. 40 degrees of
// shoulder abduction in the capture pose), and the anatomical limits (in `Dof`) are already
// shifted by it, so lower <= angle <= upper always means "anatomically possible".
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "modelcap/body/se3.hpp"
#include "modelcap/body/skeleton.hpp"

namespace modelcap {

enum class DofSet { kPaper21, kFull };

struct Dof {
  std::string name;   // "<joint>.<axis>"
  std::string axisName;  // "flexion", "abduction", ...
  int joint = -1;     // skeleton joint index the DOF rotates (its segment and all below move)
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  // unit, world coordinates, rest pose
  Twist twist;        // xi_i = [-axis x centre, axis]
  double lower = 0.0, upper = 0.0;  // radians, relative to rest (anatomical limit - restOffset)
  double restOffset = 0.0;          // radians: anatomical angle of the rest pose about this axis
};

// A body configuration: root transform g0 (world_T_rest) and one angle per revolute DOF.
struct Pose {
  SE3 root;
  Eigen::VectorXd angles;

  // [xi0 = log(g0) (6), angles]: the paper's parameter vector.
  Eigen::VectorXd toVector() const;
  static Pose fromVector(const Eigen::VectorXd& params);
};

class KinematicModel {
 public:
  KinematicModel(Skeleton skeleton, DofSet set);

  const Skeleton& skeleton() const { return skeleton_; }
  DofSet dofSet() const { return set_; }
  const std::vector<Dof>& dofs() const { return dofs_; }
  int numAngles() const { return static_cast<int>(dofs_.size()); }
  int numParams() const { return 6 + numAngles(); }  // columns of the Jacobian
  std::optional<int> dofIndex(std::string_view name) const;
  // DOF indices at a joint, in application order (first is outermost in the product).
  const std::vector<int>& jointDofs(int joint) const { return jointDofs_.at(static_cast<size_t>(joint)); }
  // DOF indices that move segment `joint`: every DOF of it and of its ancestors, root first.
  const std::vector<int>& chainDofs(int joint) const { return chainDofs_.at(static_cast<size_t>(joint)); }

  Pose zeroPose() const;  // the rest skeleton
  // Clamps every angle into [lower, upper]; returns true if anything changed.
  bool clamp(Pose* pose) const;
  bool withinLimits(const Pose& pose, double tol = 1e-12) const;

  // Sets/reads a DOF by name in anatomical terms (radians, rest offset included); returns false
  // when the model has no such DOF (e.g. "l_wrist.flexion" in the 21-DOF model).
  bool setAnatomical(Pose* pose, std::string_view dof, double radians) const;
  std::optional<double> anatomical(const Pose& pose, std::string_view dof) const;
  // Places the root so the HumanoidRoot centre is at `position` with orientation `world_R_root`.
  void setRootPlacement(Pose* pose, const Eigen::Matrix3d& world_R_root, const Eigen::Vector3d& position) const;
  Eigen::Vector3d rootPosition(const Pose& pose) const;

  // Per-joint local rotation (the H-Anim Joint "rotation" field and a BVH channel rotation):
  // L_j = prod over the joint's DOFs of exp(hat(w_i) th_i), in rest (world-aligned) axes, so
  // that world_R_segment(j) = world_R_segment(parent) * L_j. HumanoidRoot's entry is g0's R.
  std::vector<Eigen::Matrix3d> localRotations(const Pose& pose) const;
  std::map<std::string, Eigen::Matrix3d> localRotationsByName(const Pose& pose) const;
  // Inverse: angles that best reproduce the given local rotations (exact for rotations the
  // DOF set can represent; otherwise the least-squares projection onto the joint's DOFs).
  // Joints missing from the map get zero angles. The root transform is taken as given.
  Pose poseFromLocalRotations(const SE3& root, const std::vector<Eigen::Matrix3d>& local) const;
  Pose poseFromLocalRotations(const SE3& root, const std::map<std::string, Eigen::Matrix3d>& local) const;

  // The twist-coordinate update used by least-squares IK (eq. 17): g0 <- exp(hat(d xi)) g0,
  // theta <- theta + d theta, then optionally clamped to the limits.
  Pose applyUpdate(const Pose& pose, const Eigen::VectorXd& phi, bool clampToLimits = true) const;

 private:
  // Angles of the joint's DOFs reproducing local rotation L (closed form for three orthogonal
  // axes, Gauss-Newton otherwise).
  void decompose(int joint, const Eigen::Matrix3d& L, Eigen::VectorXd* angles) const;

  Skeleton skeleton_;
  DofSet set_;
  std::vector<Dof> dofs_;
  std::vector<std::vector<int>> jointDofs_;
  std::vector<std::vector<int>> chainDofs_;
};

// Result of forward kinematics for one pose.
struct FkResult {
  // world_T_segment[j]: maps rest-world coordinates of points on segment j to current world
  // coordinates (g0 g_1 ... g_j of eq. 10).
  std::vector<SE3> world_T_segment;
  // dofTwist[i]: current spatial twist of DOF i (Ad_(g0 g_1 .. g_(i-1)) xi_i, eq. 11-12).
  std::vector<Twist> dofTwist;

  Eigen::Vector3d jointPosition(const KinematicModel& model, int joint) const;
  Eigen::Vector3d sitePosition(const KinematicModel& model, int site) const;
  // world_R_joint anatomical frame in the current pose.
  Eigen::Matrix3d jointFrame(const KinematicModel& model, int joint) const;
};

// FK for the whole skeleton. `withTwists` = false skips the adjoint twists (FK only).
void forwardKinematics(const KinematicModel& model, const Pose& pose, FkResult* out, bool withTwists = true);
FkResult forwardKinematics(const KinematicModel& model, const Pose& pose);

// 3 x numParams Jacobian of the world point `x` (current world coordinates) rigidly attached
// to segment `joint`, w.r.t. phi = [dv, dw, dtheta] (see the top of this file). `out` must be
// 3 x numParams; entries of DOFs that do not move the segment are set to zero.
void pointJacobian(const KinematicModel& model, const FkResult& fk, int joint,
                   const Eigen::Vector3d& x, Eigen::Ref<Eigen::MatrixXd> out);
Eigen::MatrixXd pointJacobian(const KinematicModel& model, const FkResult& fk, int joint,
                              const Eigen::Vector3d& x);

// Tait-Bryan angles of R = exp(a1 t1) exp(a2 t2) exp(a3 t3) for three orthonormal axes
// (either handedness). Returns t1, t2, t3; at gimbal lock (|t2| = pi/2) t3 is set to 0.
Eigen::Vector3d eulerFromRotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& a1,
                                  const Eigen::Vector3d& a2, const Eigen::Vector3d& a3);

}  // namespace modelcap
