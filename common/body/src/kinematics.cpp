#include "modelcap/body/kinematics.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct DofSpec {
  const char* joint;  // base name: "shoulder" stands for l_shoulder and r_shoulder
  const char* axis;
  double x, y, z;     // left-side axis in the joint's anatomical frame
  double lowerDeg, upperDeg;  // anatomical range of motion (neutral pose = 0)
  bool paper21;
};

// Ranges of motion: typical adult active ranges (AAOS / Kapandji), rounded. The trunk values
// lump the lumbar and thoracic spine into vl5; the neck values lump the cervical spine into vc4.
constexpr DofSpec kSpecs[] = {
    {"vl5", "flexion", 1, 0, 0, -30, 90, true},
    {"vl5", "lateral", 0, 0, -1, -35, 35, true},
    {"vl5", "rotation", 0, 1, 0, -45, 45, true},
    {"vc4", "flexion", 1, 0, 0, -60, 50, false},
    {"vc4", "lateral", 0, 0, -1, -45, 45, false},
    {"vc4", "rotation", 0, 1, 0, -70, 70, false},
    {"skullbase", "flexion", 1, 0, 0, -25, 20, false},
    {"skullbase", "lateral", 0, 0, -1, -10, 10, false},
    {"skullbase", "rotation", 0, 1, 0, -10, 10, false},
    {"shoulder", "abduction", 0, 0, 1, -30, 180, true},
    {"shoulder", "flexion", -1, 0, 0, -60, 180, true},
    {"shoulder", "rotation", 0, -1, 0, -90, 70, false},
    {"elbow", "flexion", -1, 0, 0, -5, 150, true},
    {"elbow", "pronation", 0, -1, 0, -85, 80, false},
    {"wrist", "flexion", -1, 0, 0, -70, 80, false},
    {"wrist", "abduction", 0, 0, 1, -30, 20, false},
    {"hip", "flexion", -1, 0, 0, -30, 120, true},
    {"hip", "abduction", 0, 0, 1, -30, 45, true},
    {"hip", "rotation", 0, -1, 0, -45, 40, false},
    {"knee", "flexion", 1, 0, 0, -5, 145, true},
    {"ankle", "flexion", -1, 0, 0, -50, 20, false},
    {"ankle", "inversion", 0, 0, -1, -20, 35, false},
};

std::string baseName(const std::string& joint, bool* right) {
  *right = startsWith(joint, "r_");
  if (startsWith(joint, "l_") || startsWith(joint, "r_")) return joint.substr(2);
  return joint;
}

// Angles of the given axes reproducing R (see KinematicModel::decompose).
Eigen::VectorXd decomposeAxes(const Eigen::Matrix3d& R, const std::vector<Eigen::Vector3d>& axes) {
  const int m = static_cast<int>(axes.size());
  Eigen::VectorXd th = Eigen::VectorXd::Zero(m);
  if (m == 0) return th;
  if (m == 3 && std::abs(axes[0].dot(axes[1])) < 1e-9 && std::abs(axes[0].dot(axes[2])) < 1e-9 &&
      std::abs(axes[1].dot(axes[2])) < 1e-9) {
    return eulerFromRotation(R, axes[0], axes[1], axes[2]);
  }
  auto rotationOf = [&](const Eigen::VectorXd& t) {
    Eigen::Matrix3d Q = Eigen::Matrix3d::Identity();
    for (int k = 0; k < m; ++k) Q = Q * expSO3(axes[static_cast<size_t>(k)] * t[k]);
    return Q;
  };
  const Eigen::Vector3d w = logSO3(R);
  for (int k = 0; k < m; ++k) th[k] = axes[static_cast<size_t>(k)].dot(w);
  for (int iter = 0; iter < 30; ++iter) {
    const Eigen::Vector3d r = logSO3(rotationOf(th).transpose() * R);
    Eigen::MatrixXd J(3, m);
    const double h = 1e-6;
    for (int k = 0; k < m; ++k) {
      Eigen::VectorXd tp = th, tm = th;
      tp[k] += h;
      tm[k] -= h;
      J.col(k) = (logSO3(rotationOf(tp).transpose() * R) - logSO3(rotationOf(tm).transpose() * R)) / (2 * h);
    }
    const Eigen::VectorXd step = J.completeOrthogonalDecomposition().solve(-r);
    th += step;
    if (step.norm() < 1e-13) break;
  }
  return th;
}

}  // namespace

Eigen::Vector3d eulerFromRotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& a1,
                                  const Eigen::Vector3d& a2, const Eigen::Vector3d& a3) {
  const double s = a1.cross(a2).dot(a3) >= 0.0 ? 1.0 : -1.0;
  Eigen::Matrix3d A;
  A.col(0) = a1;
  A.col(1) = a2;
  A.col(2) = s * a3;
  // In the basis A: R' = Rx(t1) Ry(t2) Rz(s t3).
  const Eigen::Matrix3d Rp = A.transpose() * R * A;
  const double b = std::asin(std::clamp(Rp(0, 2), -1.0, 1.0));
  double a, c;
  if (std::abs(Rp(0, 2)) < 1.0 - 1e-12) {
    a = std::atan2(-Rp(1, 2), Rp(2, 2));
    c = std::atan2(-Rp(0, 1), Rp(0, 0));
  } else {
    a = std::atan2(Rp(2, 1), Rp(1, 1));
    c = 0.0;
  }
  return {a, b, s * c};
}

Eigen::VectorXd Pose::toVector() const {
  Eigen::VectorXd p(6 + angles.size());
  p.head<6>() = logSE3(root).vector();
  p.tail(angles.size()) = angles;
  return p;
}

Pose Pose::fromVector(const Eigen::VectorXd& params) {
  MC_CHECK(params.size() >= 6, "a pose vector has at least the 6 root parameters");
  Pose pose;
  pose.root = expSE3(Twist::fromVector(params.head<6>()));
  pose.angles = params.tail(params.size() - 6);
  return pose;
}

KinematicModel::KinematicModel(Skeleton skeleton, DofSet set) : skeleton_(std::move(skeleton)), set_(set) {
  const int n = skeleton_.size();
  jointDofs_.assign(static_cast<size_t>(n), {});
  chainDofs_.assign(static_cast<size_t>(n), {});
  for (int j = 0; j < n; ++j) {
    const Joint& joint = skeleton_.joint(j);
    bool right = false;
    const std::string base = baseName(joint.name, &right);
    std::vector<size_t> specs;
    for (size_t s = 0; s < std::size(kSpecs); ++s) {
      if (base == kSpecs[s].joint && (set == DofSet::kFull || kSpecs[s].paper21)) specs.push_back(s);
    }
    // Anatomical angles of the rest pose: the joint's rest frame relative to its parent's,
    // decomposed onto the joint's local axes.
    std::vector<Eigen::Vector3d> localAxes;
    for (size_t s : specs) {
      Eigen::Vector3d a(kSpecs[s].x, kSpecs[s].y, kSpecs[s].z);
      if (right) a = Eigen::Vector3d(a.x(), -a.y(), -a.z());
      localAxes.push_back(a);
    }
    const Eigen::Matrix3d parentFrame =
        joint.parent >= 0 ? skeleton_.joint(joint.parent).frame : Eigen::Matrix3d::Identity();
    const Eigen::VectorXd offsets = decomposeAxes(parentFrame.transpose() * joint.frame, localAxes);
    for (size_t k = 0; k < specs.size(); ++k) {
      const DofSpec& spec = kSpecs[specs[k]];
      Dof d;
      d.axisName = spec.axis;
      d.name = joint.name + "." + spec.axis;
      d.joint = j;
      d.axis = (joint.frame * localAxes[k]).normalized();
      d.twist = Twist::revolute(d.axis, joint.center);
      d.restOffset = offsets[static_cast<int>(k)];
      d.lower = spec.lowerDeg * kDeg - d.restOffset;
      d.upper = spec.upperDeg * kDeg - d.restOffset;
      jointDofs_[static_cast<size_t>(j)].push_back(static_cast<int>(dofs_.size()));
      dofs_.push_back(d);
    }
    auto& chain = chainDofs_[static_cast<size_t>(j)];
    if (joint.parent >= 0) chain = chainDofs_[static_cast<size_t>(joint.parent)];
    for (int i : jointDofs_[static_cast<size_t>(j)]) chain.push_back(i);
  }
}

std::optional<int> KinematicModel::dofIndex(std::string_view name) const {
  for (size_t i = 0; i < dofs_.size(); ++i) {
    if (dofs_[i].name == name) return static_cast<int>(i);
  }
  return std::nullopt;
}

Pose KinematicModel::zeroPose() const {
  Pose p;
  p.angles = Eigen::VectorXd::Zero(numAngles());
  return p;
}

bool KinematicModel::clamp(Pose* pose) const {
  MC_CHECK(pose->angles.size() == numAngles(), "pose does not match the model");
  bool changed = false;
  for (int i = 0; i < numAngles(); ++i) {
    const double v = std::clamp(pose->angles[i], dofs_[static_cast<size_t>(i)].lower, dofs_[static_cast<size_t>(i)].upper);
    if (v != pose->angles[i]) {
      pose->angles[i] = v;
      changed = true;
    }
  }
  return changed;
}

bool KinematicModel::withinLimits(const Pose& pose, double tol) const {
  if (pose.angles.size() != numAngles()) return false;
  for (int i = 0; i < numAngles(); ++i) {
    const auto& d = dofs_[static_cast<size_t>(i)];
    if (pose.angles[i] < d.lower - tol || pose.angles[i] > d.upper + tol) return false;
  }
  return true;
}

bool KinematicModel::setAnatomical(Pose* pose, std::string_view dof, double radians) const {
  auto i = dofIndex(dof);
  if (!i) return false;
  pose->angles[*i] = radians - dofs_[static_cast<size_t>(*i)].restOffset;
  return true;
}

std::optional<double> KinematicModel::anatomical(const Pose& pose, std::string_view dof) const {
  auto i = dofIndex(dof);
  if (!i) return std::nullopt;
  return pose.angles[*i] + dofs_[static_cast<size_t>(*i)].restOffset;
}

void KinematicModel::setRootPlacement(Pose* pose, const Eigen::Matrix3d& world_R_root,
                                      const Eigen::Vector3d& position) const {
  const Eigen::Vector3d c = skeleton_.joint(0).center;
  pose->root = SE3(world_R_root, position - world_R_root * c);
}

Eigen::Vector3d KinematicModel::rootPosition(const Pose& pose) const {
  return pose.root * skeleton_.joint(0).center;
}

std::vector<Eigen::Matrix3d> KinematicModel::localRotations(const Pose& pose) const {
  MC_CHECK(pose.angles.size() == numAngles(), "pose does not match the model");
  std::vector<Eigen::Matrix3d> out(static_cast<size_t>(skeleton_.size()), Eigen::Matrix3d::Identity());
  out[0] = pose.root.R;
  for (int j = 1; j < skeleton_.size(); ++j) {
    Eigen::Matrix3d L = Eigen::Matrix3d::Identity();
    for (int i : jointDofs(j)) L = L * expSO3(dofs_[static_cast<size_t>(i)].axis * pose.angles[i]);
    out[static_cast<size_t>(j)] = L;
  }
  return out;
}

std::map<std::string, Eigen::Matrix3d> KinematicModel::localRotationsByName(const Pose& pose) const {
  const auto v = localRotations(pose);
  std::map<std::string, Eigen::Matrix3d> out;
  for (int j = 0; j < skeleton_.size(); ++j) out[skeleton_.joint(j).name] = v[static_cast<size_t>(j)];
  return out;
}

void KinematicModel::decompose(int joint, const Eigen::Matrix3d& L, Eigen::VectorXd* angles) const {
  const auto& ids = jointDofs(joint);
  std::vector<Eigen::Vector3d> axes;
  for (int i : ids) axes.push_back(dofs_[static_cast<size_t>(i)].axis);
  const Eigen::VectorXd th = decomposeAxes(L, axes);
  for (size_t k = 0; k < ids.size(); ++k) (*angles)[ids[k]] = th[static_cast<int>(k)];
}

Pose KinematicModel::poseFromLocalRotations(const SE3& root, const std::vector<Eigen::Matrix3d>& local) const {
  MC_CHECK(static_cast<int>(local.size()) == skeleton_.size(), "one local rotation per joint");
  Pose p = zeroPose();
  p.root = root;
  for (int j = 1; j < skeleton_.size(); ++j) decompose(j, local[static_cast<size_t>(j)], &p.angles);
  return p;
}

Pose KinematicModel::poseFromLocalRotations(const SE3& root,
                                            const std::map<std::string, Eigen::Matrix3d>& local) const {
  std::vector<Eigen::Matrix3d> v(static_cast<size_t>(skeleton_.size()), Eigen::Matrix3d::Identity());
  for (const auto& [name, R] : local) {
    if (auto j = skeleton_.indexOf(name)) v[static_cast<size_t>(*j)] = R;
  }
  return poseFromLocalRotations(root, v);
}

Pose KinematicModel::applyUpdate(const Pose& pose, const Eigen::VectorXd& phi, bool clampToLimits) const {
  MC_CHECK(phi.size() == numParams(), "update size does not match the model");
  Pose out;
  out.root = expSE3(Twist::fromVector(phi.head<6>())) * pose.root;
  out.angles = pose.angles + phi.tail(numAngles());
  if (clampToLimits) clamp(&out);
  return out;
}

Eigen::Vector3d FkResult::jointPosition(const KinematicModel& model, int joint) const {
  return world_T_segment[static_cast<size_t>(joint)] * model.skeleton().joint(joint).center;
}

Eigen::Vector3d FkResult::sitePosition(const KinematicModel& model, int site) const {
  const Site& s = model.skeleton().sites()[static_cast<size_t>(site)];
  return world_T_segment[static_cast<size_t>(s.joint)] * s.position;
}

Eigen::Matrix3d FkResult::jointFrame(const KinematicModel& model, int joint) const {
  return world_T_segment[static_cast<size_t>(joint)].R * model.skeleton().joint(joint).frame;
}

void forwardKinematics(const KinematicModel& model, const Pose& pose, FkResult* out, bool withTwists) {
  MC_CHECK(pose.angles.size() == model.numAngles(), "pose does not match the model");
  const Skeleton& sk = model.skeleton();
  const auto& dofs = model.dofs();
  out->world_T_segment.resize(static_cast<size_t>(sk.size()));
  if (withTwists) out->dofTwist.resize(dofs.size());
  for (int j = 0; j < sk.size(); ++j) {
    const Joint& joint = sk.joint(j);
    SE3 g = joint.parent < 0 ? pose.root : out->world_T_segment[static_cast<size_t>(joint.parent)];
    for (int i : model.jointDofs(j)) {
      const Dof& d = dofs[static_cast<size_t>(i)];
      if (withTwists) out->dofTwist[static_cast<size_t>(i)] = adjoint(g, d.twist);
      g = g * expRevolute(d.axis, joint.center, pose.angles[i]);
    }
    out->world_T_segment[static_cast<size_t>(j)] = g;
  }
}

FkResult forwardKinematics(const KinematicModel& model, const Pose& pose) {
  FkResult r;
  forwardKinematics(model, pose, &r, true);
  return r;
}

void pointJacobian(const KinematicModel& model, const FkResult& fk, int joint, const Eigen::Vector3d& x,
                   Eigen::Ref<Eigen::MatrixXd> out) {
  MC_CHECK(out.rows() == 3 && out.cols() == model.numParams(), "Jacobian must be 3 x numParams");
  MC_CHECK(fk.dofTwist.size() == model.dofs().size(), "forward kinematics ran without twists");
  out.setZero();
  out.block<3, 3>(0, 0).setIdentity();
  out.block<3, 3>(0, 3) = -hat(x);
  for (int i : model.chainDofs(joint)) {
    const Twist& xi = fk.dofTwist[static_cast<size_t>(i)];
    out.col(6 + i) = xi.w.cross(x) + xi.v;
  }
}

Eigen::MatrixXd pointJacobian(const KinematicModel& model, const FkResult& fk, int joint, const Eigen::Vector3d& x) {
  Eigen::MatrixXd J(3, model.numParams());
  pointJacobian(model, fk, joint, x, J);
  return J;
}

}  // namespace modelcap
