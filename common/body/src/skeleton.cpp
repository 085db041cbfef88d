#include "modelcap/body/skeleton.hpp"

#include <algorithm>
#include <cmath>

#include "modelcap/body/se3.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

// Anthropometric table: positions as fractions of stature H (sole to vertex), neutral pose,
// left side (+X); the right side mirrors x. Heights follow Drillis & Contini's segment
// proportions (ankle 0.039 H, knee 0.285 H, shoulder 0.818 H, elbow 0.630 H, wrist 0.485 H,
// hand 0.108 H, foot 0.152 H); lateral offsets and trunk/neck heights are tuned so that a
// 1.75 m figure lands on H-Anim's nominal LOA 1 centres within about 1 cm. Limbs are kept
// vertical and the figure symmetric (z = 0) so the neutral frames are exactly identity.
struct TableJoint {
  const char* name;
  const char* segment;
  const char* parent;
  double x, y, z;
};

constexpr TableJoint kTable[] = {
    {"HumanoidRoot", "", nullptr, 0.0, 0.4709, 0.0},
    {"sacroiliac", "pelvis", "HumanoidRoot", 0.0, 0.5228, 0.0},
    {"l_hip", "l_thigh", "sacroiliac", 0.0549, 0.5214, 0.0},
    {"l_knee", "l_calf", "l_hip", 0.0549, 0.2850, 0.0},
    {"l_ankle", "l_hindfoot", "l_knee", 0.0549, 0.0390, 0.0},
    {"r_hip", "r_thigh", "sacroiliac", -0.0549, 0.5214, 0.0},
    {"r_knee", "r_calf", "r_hip", -0.0549, 0.2850, 0.0},
    {"r_ankle", "r_hindfoot", "r_knee", -0.0549, 0.0390, 0.0},
    {"vl5", "c7", "HumanoidRoot", 0.0, 0.6039, 0.0},
    {"vc4", "c4", "vl5", 0.0, 0.8949, 0.0},
    {"skullbase", "skull", "vc4", 0.0, 0.9262, 0.0},
    {"l_shoulder", "l_upperarm", "vl5", 0.1160, 0.8180, 0.0},
    {"l_elbow", "l_forearm", "l_shoulder", 0.1160, 0.6300, 0.0},
    {"l_wrist", "l_hand", "l_elbow", 0.1160, 0.4850, 0.0},
    {"r_shoulder", "r_upperarm", "vl5", -0.1160, 0.8180, 0.0},
    {"r_elbow", "r_forearm", "r_shoulder", -0.1160, 0.6300, 0.0},
    {"r_wrist", "r_hand", "r_elbow", -0.1160, 0.4850, 0.0},
};

struct TableSite {
  const char* name;
  const char* joint;
  double x, y, z;
};

constexpr TableSite kSites[] = {
    {"skull_tip", "skullbase", 0.0, 1.0, 0.0},
    {"l_hand_tip", "l_wrist", 0.1160, 0.3770, 0.0},
    {"r_hand_tip", "r_wrist", -0.1160, 0.3770, 0.0},
    {"l_forefoot_tip", "l_ankle", 0.0549, 0.0, 0.1100},
    {"r_forefoot_tip", "r_ankle", -0.0549, 0.0, 0.1100},
    {"l_heel", "l_ankle", 0.0549, 0.0, -0.0300},
    {"r_heel", "r_ankle", -0.0549, 0.0, -0.0300},
};

// Which site ends the bone of a leaf joint.
constexpr std::pair<const char*, const char*> kDistalSites[] = {
    {"skullbase", "skull_tip"},    {"l_wrist", "l_hand_tip"},         {"r_wrist", "r_hand_tip"},
    {"l_ankle", "l_forefoot_tip"}, {"r_ankle", "r_forefoot_tip"},
};

// Rotates joint `root` and everything below it (joints and sites) about its centre.
void rotateSubtree(std::vector<Joint>& joints, std::vector<Site>& sites, int root,
                   const Eigen::Matrix3d& R) {
  const Eigen::Vector3d pivot = joints[static_cast<size_t>(root)].center;
  auto inSubtree = [&](int j) {
    while (j >= 0) {
      if (j == root) return true;
      j = joints[static_cast<size_t>(j)].parent;
    }
    return false;
  };
  for (size_t j = 0; j < joints.size(); ++j) {
    if (inSubtree(static_cast<int>(j))) joints[j].center = pivot + R * (joints[j].center - pivot);
  }
  for (auto& s : sites) {
    if (inSubtree(s.joint)) s.position = pivot + R * (s.position - pivot);
  }
}

}  // namespace

Status SkeletonOptions::validate() const {
  if (!(height_m > 0.2 && height_m < 3.5)) return invalidArgument(str("height_m ", height_m, " is not in (0.2, 3.5)"));
  if (!(armAbduction_deg >= 0 && armAbduction_deg <= 90)) return invalidArgument("armAbduction_deg must be in [0, 90]");
  if (!(legAbduction_deg >= 0 && legAbduction_deg <= 30)) return invalidArgument("legAbduction_deg must be in [0, 30]");
  return Status::ok();
}

Skeleton Skeleton::hanim(const SkeletonOptions& options) {
  MC_CHECK(options.validate().isOk(), options.validate().message());
  Skeleton s;
  const double H = options.height_m;
  for (const auto& t : kTable) {
    Joint j;
    j.name = t.name;
    j.segment = t.segment;
    j.parent = t.parent ? *s.indexOf(t.parent) : -1;
    j.center = Eigen::Vector3d(t.x, t.y, t.z) * H;
    s.joints_.push_back(j);
  }
  for (const auto& t : kSites) {
    s.sites_.push_back({t.name, *s.indexOf(t.joint), Eigen::Vector3d(t.x, t.y, t.z) * H});
  }
  s.distalSite_.assign(s.joints_.size(), -1);
  for (const auto& [joint, site] : kDistalSites) {
    s.distalSite_[static_cast<size_t>(*s.indexOf(joint))] = *s.siteIndexOf(site);
  }
  s.neutralBone_.resize(s.joints_.size());
  for (int j = 0; j < s.size(); ++j) s.neutralBone_[static_cast<size_t>(j)] = s.boneDirection(j);

  if (options.pose == RestPose::kCapture) {
    const double arm = options.armAbduction_deg * M_PI / 180.0;
    const double leg = options.legAbduction_deg * M_PI / 180.0;
    const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
    // Abduction of the left limbs is a rotation about +Z (the hand moves towards +X).
    rotateSubtree(s.joints_, s.sites_, *s.indexOf("l_shoulder"), expSO3(z * arm));
    rotateSubtree(s.joints_, s.sites_, *s.indexOf("r_shoulder"), expSO3(-z * arm));
    rotateSubtree(s.joints_, s.sites_, *s.indexOf("l_hip"), expSO3(z * leg));
    rotateSubtree(s.joints_, s.sites_, *s.indexOf("r_hip"), expSO3(-z * leg));
    // Keep the soles on the floor after spreading the legs.
    double minY = 1e9;
    for (const auto& site : s.sites_) minY = std::min(minY, site.position.y());
    const Eigen::Vector3d lift(0.0, -minY, 0.0);
    for (auto& j : s.joints_) j.center += lift;
    for (auto& site : s.sites_) site.position += lift;
    s.alignFramesToBones();
  }
  s.pose_ = options.pose;
  return s;
}

Skeleton Skeleton::neutral(double height_m) {
  SkeletonOptions o;
  o.height_m = height_m;
  o.pose = RestPose::kNeutral;
  return hanim(o);
}

Skeleton Skeleton::capture(double height_m) {
  SkeletonOptions o;
  o.height_m = height_m;
  o.pose = RestPose::kCapture;
  return hanim(o);
}

std::optional<int> Skeleton::indexOf(std::string_view name) const {
  for (size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].name == name) return static_cast<int>(i);
  }
  return std::nullopt;
}

std::optional<int> Skeleton::indexOfSegment(std::string_view segment) const {
  if (segment.empty()) return std::nullopt;
  for (size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].segment == segment) return static_cast<int>(i);
  }
  return std::nullopt;
}

std::optional<int> Skeleton::siteIndexOf(std::string_view name) const {
  for (size_t i = 0; i < sites_.size(); ++i) {
    if (sites_[i].name == name) return static_cast<int>(i);
  }
  return std::nullopt;
}

std::vector<int> Skeleton::children(int joint) const {
  std::vector<int> out;
  for (size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].parent == joint) out.push_back(static_cast<int>(i));
  }
  return out;
}

std::optional<int> Skeleton::primaryChild(int joint) const {
  const std::string& n = joints_.at(static_cast<size_t>(joint)).name;
  static const std::pair<const char*, const char*> kPrimary[] = {
      {"HumanoidRoot", "vl5"}, {"vl5", "vc4"},          {"vc4", "skullbase"},
      {"l_hip", "l_knee"},     {"l_knee", "l_ankle"},   {"r_hip", "r_knee"},
      {"r_knee", "r_ankle"},   {"l_shoulder", "l_elbow"}, {"l_elbow", "l_wrist"},
      {"r_shoulder", "r_elbow"}, {"r_elbow", "r_wrist"},
  };
  for (const auto& [from, to] : kPrimary) {
    if (n == from) {
      auto c = indexOf(to);
      if (c && joints_[static_cast<size_t>(*c)].parent == joint) return c;
    }
  }
  const auto kids = children(joint);
  if (kids.size() == 1) return kids[0];
  return std::nullopt;
}

Eigen::Vector3d Skeleton::boneDirection(int joint) const {
  const auto& j = joints_.at(static_cast<size_t>(joint));
  if (j.name == "HumanoidRoot" || j.name == "sacroiliac") return Eigen::Vector3d::Zero();
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  if (auto c = primaryChild(joint)) {
    d = joints_[static_cast<size_t>(*c)].center - j.center;
  } else if (static_cast<size_t>(joint) < distalSite_.size() && distalSite_[static_cast<size_t>(joint)] >= 0) {
    d = sites_[static_cast<size_t>(distalSite_[static_cast<size_t>(joint)])].position - j.center;
  }
  const double n = d.norm();
  return n > 1e-12 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::Zero();
}

double Skeleton::height() const {
  double lo = 1e9, hi = -1e9;
  for (const auto& s : sites_) {
    lo = std::min(lo, s.position.y());
    hi = std::max(hi, s.position.y());
  }
  for (const auto& j : joints_) {
    lo = std::min(lo, j.center.y());
    hi = std::max(hi, j.center.y());
  }
  return hi - lo;
}

Skeleton Skeleton::scaledToHeight(double height_m) const {
  MC_CHECK(height_m > 0.0, "height must be positive");
  Skeleton s = *this;
  const double k = height_m / height();
  for (auto& j : s.joints_) j.center *= k;
  for (auto& site : s.sites_) site.position *= k;
  return s;
}

double Skeleton::segmentLength(int joint) const {
  const auto& j = joints_.at(static_cast<size_t>(joint));
  if (auto c = primaryChild(joint)) return (joints_[static_cast<size_t>(*c)].center - j.center).norm();
  const int site = distalSite_.at(static_cast<size_t>(joint));
  if (site >= 0) return (sites_[static_cast<size_t>(site)].position - j.center).norm();
  return 0.0;
}

Status Skeleton::setCenters(const std::map<std::string, Eigen::Vector3d>& centers, bool realignFrames) {
  for (const auto& [name, c] : centers) {
    if (!indexOf(name)) return invalidArgument(str("setCenters: unknown H-Anim joint '", name, "'"));
    if (!c.allFinite()) return invalidArgument(str("setCenters: centre of '", name, "' is not finite"));
  }
  for (const auto& [name, c] : centers) joints_[static_cast<size_t>(*indexOf(name))].center = c;
  if (realignFrames) alignFramesToBones();
  return Status::ok();
}

Status Skeleton::setSites(const std::map<std::string, Eigen::Vector3d>& sites, bool realignFrames) {
  for (const auto& [name, p] : sites) {
    if (!siteIndexOf(name)) return invalidArgument(str("setSites: unknown site '", name, "'"));
    if (!p.allFinite()) return invalidArgument(str("setSites: site '", name, "' is not finite"));
  }
  for (const auto& [name, p] : sites) sites_[static_cast<size_t>(*siteIndexOf(name))].position = p;
  if (realignFrames) alignFramesToBones();
  return Status::ok();
}

void Skeleton::alignFramesToBones() {
  for (int j = 0; j < size(); ++j) {
    auto& joint = joints_[static_cast<size_t>(j)];
    const Eigen::Vector3d now = boneDirection(j);
    const Eigen::Vector3d ref = neutralBone_[static_cast<size_t>(j)];
    if (now.isZero() || ref.isZero()) {
      joint.frame = joint.parent >= 0 ? joints_[static_cast<size_t>(joint.parent)].frame
                                      : Eigen::Matrix3d::Identity();
    } else {
      joint.frame = rotationBetween(ref, now);
    }
  }
}

}  // namespace modelcap
