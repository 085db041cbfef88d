#include "modelcap/body/motion.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

constexpr double kDeg = M_PI / 180.0;

std::string canonical(std::string_view name) {
  const size_t colon = name.rfind(':');
  if (colon != std::string_view::npos) name = name.substr(colon + 1);
  std::string out;
  for (char c : name) {
    if (c != '_' && c != ' ' && c != '-')
      out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  }
  return out;
}

// Candidate file names per H-Anim joint, best first ("Left"/"l_" forms are generated for the
// right side). H-Anim names themselves are matched first.
struct Candidates {
  const char* joint;
  std::vector<std::string> names;
};

const std::vector<Candidates>& candidateTable() {
  static const std::vector<Candidates> t = {
      {"HumanoidRoot", {"Hips", "Pelvis", "Hip", "Root"}},
      {"sacroiliac", {}},
      {"l_hip", {"LeftUpLeg", "LeftUpperLeg", "LeftThigh", "LeftHip", "LThigh"}},
      {"l_knee", {"LeftLeg", "LeftLowerLeg", "LeftShin", "LeftKnee", "LShin"}},
      {"l_ankle", {"LeftFoot", "LeftAnkle", "LFoot"}},
      {"vl5",
       {"Spine2", "Spine1", "Chest2", "Chest", "UpperChest", "Spine", "LowerBack", "Abdomen"}},
      {"vc4", {"Neck1", "Neck", "LowerNeck"}},
      {"skullbase", {"Head"}},
      {"l_shoulder", {"LeftArm", "LeftUpperArm", "LeftShoulder", "LShldr"}},
      {"l_elbow", {"LeftForeArm", "LeftLowerArm", "LeftElbow", "LForeArm"}},
      {"l_wrist", {"LeftHand", "LeftWrist", "LHand"}},
  };
  return t;
}

std::string mirrorName(const std::string& n) {
  if (startsWith(n, "Left")) return "Right" + n.substr(4);
  if (startsWith(n, "L")) return "R" + n.substr(1);
  return n;
}

// Nearest signed coordinate axis.
Eigen::Vector3d snapToAxis(const Eigen::Vector3d& v) {
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  a[k] = v[k] >= 0 ? 1.0 : -1.0;
  return a;
}

double smoothstep01(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

}  // namespace

double metresPerUnit(BvhUnits units) {
  switch (units) {
    case BvhUnits::kAuto:
      return 0.0;
    case BvhUnits::kMetres:
      return 1.0;
    case BvhUnits::kCentimetres:
      return 0.01;
    case BvhUnits::kMillimetres:
      return 0.001;
    case BvhUnits::kInches:
      return 0.0254;
    case BvhUnits::kFeet:
      return 0.3048;
    case BvhUnits::kCmuAsf:
      return 0.0254 / 0.45;
  }
  return 1.0;
}

std::vector<std::pair<std::string, int>> mapBvhJoints(const BvhData& bvh,
                                                      const Skeleton& skeleton) {
  std::vector<std::string> canon(bvh.joints.size());
  for (size_t i = 0; i < bvh.joints.size(); ++i)
    canon[i] = bvh.joints[i].endSite ? "" : canonical(bvh.joints[i].name);
  auto find = [&](const std::string& want, const std::vector<bool>& used) -> int {
    const std::string c = canonical(want);
    for (size_t i = 0; i < canon.size(); ++i) {
      if (!used[i] && !canon[i].empty() && canon[i] == c) return static_cast<int>(i);
    }
    return -1;
  };
  std::vector<bool> used(bvh.joints.size(), false);
  std::vector<std::pair<std::string, int>> out;
  for (const auto& j : skeleton.joints()) {
    std::vector<std::string> names = {j.name};
    for (const auto& row : candidateTable()) {
      if (j.name == row.joint) names.insert(names.end(), row.names.begin(), row.names.end());
      if (startsWith(j.name, "r_") && std::string("l_") + j.name.substr(2) == row.joint) {
        for (const auto& n : row.names) names.push_back(mirrorName(n));
      }
    }
    int hit = -1;
    for (const auto& n : names) {
      hit = find(n, used);
      if (hit >= 0) break;
    }
    if (hit >= 0) used[static_cast<size_t>(hit)] = true;
    out.emplace_back(j.name, hit);
  }
  return out;
}

Result<MotionClip> retargetBvh(const BvhData& bvh, const KinematicModel& model,
                               const RetargetOptions& options, RetargetReport* report) {
  const Skeleton& sk = model.skeleton();
  const int n = sk.size();
  if (bvh.joints.empty()) return invalidArgument("retargetBvh: the BVH has no joints");
  const auto mapping = mapBvhJoints(bvh, sk);
  std::vector<int> map(static_cast<size_t>(n), -1);
  for (int j = 0; j < n; ++j) map[static_cast<size_t>(j)] = mapping[static_cast<size_t>(j)].second;
  if (map[0] < 0) {
    // Fall back to the file's root joint.
    map[0] = 0;
  }
  const auto rest = bvh.globalTransforms(-1);
  auto restPos = [&](int b) { return rest[static_cast<size_t>(b)].t; };
  auto mapped = [&](const char* name) { return map[static_cast<size_t>(*sk.indexOf(name))]; };

  // Axes: up from root to head, left from the right to the left hip (or shoulder).
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  if (options.up == BvhUp::kZ) up = Eigen::Vector3d::UnitZ();
  if (options.up == BvhUp::kAuto) {
    int head = mapped("skullbase");
    if (head < 0) head = mapped("vc4");
    if (head >= 0 && (restPos(head) - restPos(map[0])).norm() > 1e-9)
      up = snapToAxis(restPos(head) - restPos(map[0]));
  }
  Eigen::Vector3d left = Eigen::Vector3d::Zero();
  for (auto [l, r] : {std::pair{"l_hip", "r_hip"}, std::pair{"l_shoulder", "r_shoulder"}}) {
    if (mapped(l) >= 0 && mapped(r) >= 0) {
      Eigen::Vector3d d = restPos(mapped(l)) - restPos(mapped(r));
      d -= d.dot(up) * up;
      if (d.norm() > 1e-9) {
        left = snapToAxis(d);
        break;
      }
    }
  }
  if (left.isZero() || std::abs(left.dot(up)) > 0.5)
    left =
        up.isApprox(Eigen::Vector3d::UnitX()) ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d forward = left.cross(up);
  Eigen::Matrix3d M;
  M.row(0) = left.transpose();
  M.row(1) = up.transpose();
  M.row(2) = forward.transpose();

  // Units from the rest-pose height along `up`.
  double lo = 1e300, hi = -1e300;
  for (const auto& g : rest) {
    lo = std::min(lo, g.t.dot(up));
    hi = std::max(hi, g.t.dot(up));
  }
  const double fileHeight = hi - lo;
  double s = metresPerUnit(options.units);
  if (s == 0.0) {
    if (!(fileHeight > 0.0))
      return invalidArgument("retargetBvh: the rest pose has no height; give the units");
    double best = 1e300;
    for (BvhUnits u : {BvhUnits::kMetres, BvhUnits::kCentimetres, BvhUnits::kMillimetres,
                       BvhUnits::kInches, BvhUnits::kFeet, BvhUnits::kCmuAsf}) {
      const double e = std::abs(std::log(fileHeight * metresPerUnit(u) / 1.7));
      if (e < best) {
        best = e;
        s = metresPerUnit(u);
      }
    }
  }
  auto conv = [&](const Eigen::Vector3d& p) -> Eigen::Vector3d { return s * (M * p); };

  // Rest corrections C_j: our rest bone direction -> the file's rest bone direction.
  std::vector<Eigen::Matrix3d> C(static_cast<size_t>(n), Eigen::Matrix3d::Identity());
  for (int j = 1; j < n; ++j) {
    const int b = map[static_cast<size_t>(j)];
    if (b < 0) continue;
    Eigen::Vector3d ours = Eigen::Vector3d::Zero(), theirs = Eigen::Vector3d::Zero();
    int d = j;
    while (true) {
      auto c = sk.primaryChild(d);
      if (!c) break;
      d = *c;
      if (map[static_cast<size_t>(d)] >= 0) break;
    }
    if (d != j && map[static_cast<size_t>(d)] >= 0) {
      ours = sk.joint(d).center - sk.joint(j).center;
      theirs = conv(restPos(map[static_cast<size_t>(d)]) - restPos(b));
    } else {
      ours = sk.boneDirection(j);
      for (int c : bvh.children(b))
        theirs += (M * bvh.joints[static_cast<size_t>(c)].offset).normalized();
    }
    if (ours.norm() > 1e-9 && theirs.norm() > 1e-9)
      C[static_cast<size_t>(j)] = rotationBetween(ours, theirs);
  }

  const int root = map[0];
  const Eigen::Vector3d cRoot = sk.joint(0).center;
  const double fileHip = (conv(restPos(root)).y() - s * lo);
  const double k = options.scaleRootToSkeleton && fileHip > 1e-9 ? cRoot.y() / fileHip : 1.0;

  MotionClip clip;
  clip.fps = 1.0 / bvh.frameTime;
  clip.frames.reserve(static_cast<size_t>(bvh.numFrames()));
  Eigen::Vector3d firstRoot = Eigen::Vector3d::Zero();
  std::vector<Eigen::Matrix3d> W(static_cast<size_t>(n)), L(static_cast<size_t>(n));
  for (int f = 0; f < bvh.numFrames(); ++f) {
    const auto g = bvh.globalTransforms(f);
    for (int j = 0; j < n; ++j) {
      const int b = map[static_cast<size_t>(j)];
      const int p = sk.joint(j).parent;
      if (b >= 0) {
        W[static_cast<size_t>(j)] =
            M * g[static_cast<size_t>(b)].R * M.transpose() * C[static_cast<size_t>(j)];
      } else {
        W[static_cast<size_t>(j)] =
            p >= 0 ? W[static_cast<size_t>(p)] : Eigen::Matrix3d::Identity();
      }
      L[static_cast<size_t>(j)] =
          p >= 0
              ? Eigen::Matrix3d(W[static_cast<size_t>(p)].transpose() * W[static_cast<size_t>(j)])
              : W[static_cast<size_t>(j)];
    }
    const Eigen::Vector3d q = conv(g[static_cast<size_t>(root)].t);
    if (f == 0) firstRoot = q;
    Eigen::Vector3d pos;
    if (options.floorAtZero) {
      pos = cRoot + k * (q - Eigen::Vector3d(0.0, fileHip, 0.0));
    } else {
      pos = cRoot + k * (q - firstRoot);
    }
    const SE3 g0(W[0], pos - W[0] * cRoot);
    Pose pose = model.poseFromLocalRotations(g0, L);
    if (options.clampToLimits) model.clamp(&pose);
    clip.frames.push_back(std::move(pose));
  }
  if (report) {
    report->metresPerUnit = s;
    report->ours_R_file = M;
    report->mapping.clear();
    for (int j = 0; j < n; ++j) {
      const int b = map[static_cast<size_t>(j)];
      report->mapping.emplace_back(sk.joint(j).name,
                                   b >= 0 ? bvh.joints[static_cast<size_t>(b)].name : "");
    }
  }
  return clip;
}

BvhData clipToBvh(const KinematicModel& model, const MotionClip& clip, double unitsPerMetre) {
  const Skeleton& sk = model.skeleton();
  BvhData bvh;
  bvh.frameTime = 1.0 / clip.fps;
  std::vector<int> bvhIndex(static_cast<size_t>(sk.size()), -1);
  int channels = 0;
  for (int j = 0; j < sk.size(); ++j) {
    const Joint& jt = sk.joint(j);
    BvhJoint b;
    b.name = jt.name;
    b.parent = jt.parent >= 0 ? bvhIndex[static_cast<size_t>(jt.parent)] : -1;
    b.offset =
        (jt.parent >= 0 ? jt.center - sk.joint(jt.parent).center : jt.center) * unitsPerMetre;
    if (jt.parent < 0) {
      b.channels = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition};
    }
    b.channels.insert(b.channels.end(),
                      {BvhChannel::kZrotation, BvhChannel::kXrotation, BvhChannel::kYrotation});
    b.firstChannel = channels;
    channels += static_cast<int>(b.channels.size());
    bvhIndex[static_cast<size_t>(j)] = static_cast<int>(bvh.joints.size());
    bvh.joints.push_back(b);
    // End sites for the sites ending a leaf joint's bone.
    if (sk.children(j).empty()) {
      for (const auto& site : sk.sites()) {
        if (site.joint != j) continue;
        const Eigen::Vector3d d = site.position - jt.center;
        if (sk.boneDirection(j).isZero() || d.normalized().dot(sk.boneDirection(j)) < 0.999)
          continue;
        BvhJoint e;
        e.name = jt.name + "_End";
        e.parent = bvhIndex[static_cast<size_t>(j)];
        e.endSite = true;
        e.offset = d * unitsPerMetre;
        e.firstChannel = channels;
        bvh.joints.push_back(e);
      }
    }
  }
  // Re-order depth-first so the file lists joints the way formatBvh writes them.
  bvh.motion.resize(static_cast<Eigen::Index>(clip.frames.size()), channels);
  const Eigen::Vector3d ez = Eigen::Vector3d::UnitZ(), ex = Eigen::Vector3d::UnitX(),
                        ey = Eigen::Vector3d::UnitY();
  for (size_t f = 0; f < clip.frames.size(); ++f) {
    const Pose& p = clip.frames[f];
    const auto L = model.localRotations(p);
    for (int j = 0; j < sk.size(); ++j) {
      const BvhJoint& b = bvh.joints[static_cast<size_t>(bvhIndex[static_cast<size_t>(j)])];
      int c = b.firstChannel;
      if (j == 0) {
        const Eigen::Vector3d pos = model.rootPosition(p) * unitsPerMetre;
        for (int k = 0; k < 3; ++k) bvh.motion(static_cast<Eigen::Index>(f), c++) = pos[k];
      }
      const Eigen::Vector3d e = eulerFromRotation(L[static_cast<size_t>(j)], ez, ex, ey) / kDeg;
      for (int k = 0; k < 3; ++k) bvh.motion(static_cast<Eigen::Index>(f), c++) = e[k];
    }
  }
  return bvh;
}

Status ProceduralOptions::validate() const {
  if (frames < 1 || frames > 1000000) return invalidArgument("frames must be in 1..1000000");
  if (!(fps > 0.0 && fps <= 10000.0)) return invalidArgument("fps must be in (0, 10000]");
  return Status::ok();
}

namespace {

// Builds a clip from a function filling anatomical angles and the root placement per frame.
template <typename F>
MotionClip buildClip(const KinematicModel& model, const ProceduralOptions& o, F&& fill) {
  MC_CHECK(o.validate().isOk(), o.validate().message());
  MotionClip clip;
  clip.fps = o.fps;
  const Eigen::Vector3d c = model.skeleton().joint(0).center;
  for (int f = 0; f < o.frames; ++f) {
    Pose p = model.zeroPose();
    Eigen::Vector3d rootOffset = Eigen::Vector3d::Zero();
    double yaw = 0.0;
    auto set = [&](const std::string& dof, double deg) {
      model.setAnatomical(&p, dof, deg * kDeg);
    };
    // Arms hang at the sides unless the motion says otherwise.
    set("l_shoulder.abduction", 8.0);
    set("r_shoulder.abduction", 8.0);
    set("l_hip.abduction", 0.0);
    set("r_hip.abduction", 0.0);
    fill(f, f / o.fps, set, &rootOffset, &yaw);
    model.setRootPlacement(&p, expSO3(Eigen::Vector3d(0.0, yaw * kDeg, 0.0)), c + rootOffset);
    model.clamp(&p);
    clip.frames.push_back(std::move(p));
  }
  return clip;
}

template <typename Set>
void gait(double phase, double hipAmp, double kneeAmp, double kneeBase, double armAmp, double elbow,
          Set& set) {
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "l_" : "r_";
    const double ph = phase + (side == 0 ? 0.0 : M_PI);
    set(s + "hip.flexion", hipAmp * std::sin(ph));
    // The knee flexes most in swing, just after the hip starts forwards.
    set(s + "knee.flexion",
        kneeBase + kneeAmp * 0.5 * (1.0 + std::sin(ph + 0.9 * M_PI / 2 + M_PI / 2)));
    set(s + "ankle.flexion", 8.0 * std::sin(ph - 0.5));
    set(s + "shoulder.flexion", -armAmp * std::sin(ph));
    set(s + "elbow.flexion", elbow + 0.5 * armAmp * (1.0 - std::sin(ph)));
  }
}

}  // namespace

MotionClip armRaiseMotion(const KinematicModel& model, const ProceduralOptions& o) {
  const double rest =
      model.dofIndex("l_shoulder.abduction")
          ? model.dofs()[static_cast<size_t>(*model.dofIndex("l_shoulder.abduction"))].restOffset /
                kDeg
          : 0.0;
  return buildClip(model, o, [&](int f, double, auto& set, Eigen::Vector3d*, double*) {
    const double u = o.frames > 1 ? static_cast<double>(f) / (o.frames - 1) : 0.0;
    const double a = rest + (150.0 - rest) * 0.5 * (1.0 - std::cos(2.0 * M_PI * u));
    set("l_shoulder.abduction", a);
    set("r_shoulder.abduction", a);
  });
}

MotionClip walkMotion(const KinematicModel& model, const ProceduralOptions& o) {
  const double period = 1.1, speed = 1.2;
  return buildClip(model, o, [&](int, double t, auto& set, Eigen::Vector3d* root, double* yaw) {
    const double ph = 2.0 * M_PI * t / period;
    gait(ph, 22.0, 55.0, 5.0, 18.0, 15.0, set);
    set("vl5.rotation", -4.0 * std::sin(ph));
    *yaw = 4.0 * std::sin(ph);
    *root = Eigen::Vector3d(0.0, -0.015 + 0.015 * std::cos(2.0 * ph), speed * t);
  });
}

MotionClip runMotion(const KinematicModel& model, const ProceduralOptions& o) {
  const double period = 0.7, speed = 3.0;
  return buildClip(model, o, [&](int, double t, auto& set, Eigen::Vector3d* root, double* yaw) {
    const double ph = 2.0 * M_PI * t / period;
    gait(ph, 40.0, 90.0, 15.0, 35.0, 80.0, set);
    set("vl5.flexion", 10.0);
    set("vl5.rotation", -7.0 * std::sin(ph));
    *yaw = 5.0 * std::sin(ph);
    // Flight phases lift the body twice per stride.
    *root = Eigen::Vector3d(0.0, -0.03 + 0.05 * std::abs(std::cos(ph)), speed * t);
  });
}

MotionClip jumpMotion(const KinematicModel& model, const ProceduralOptions& o) {
  return buildClip(model, o, [&](int f, double, auto& set, Eigen::Vector3d* root, double*) {
    const double u = o.frames > 1 ? static_cast<double>(f) / (o.frames - 1) : 0.0;
    // 0-0.3 crouch, 0.3-0.4 push off, 0.4-0.7 flight (ballistic), 0.7-0.85 landing, then stand.
    double crouch = 0.0, height = 0.0;
    if (u < 0.3) {
      crouch = smoothstep01(u / 0.3);
    } else if (u < 0.4) {
      crouch = 1.0 - smoothstep01((u - 0.3) / 0.1);
    } else if (u < 0.7) {
      const double v = (u - 0.4) / 0.3;
      height = 0.35 * 4.0 * v * (1.0 - v);
    } else if (u < 0.85) {
      crouch = 0.6 * std::sin(M_PI * (u - 0.7) / 0.15);
    }
    const double knee = 90.0 * crouch;
    for (const std::string s : {"l_", "r_"}) {
      set(s + "hip.flexion", 0.55 * knee);
      set(s + "knee.flexion", knee);
      set(s + "ankle.flexion", 0.35 * knee);
      set(s + "shoulder.flexion", u < 0.4 ? -40.0 * crouch : 150.0 * height / 0.35);
      set(s + "elbow.flexion", 20.0);
    }
    set("vl5.flexion", 25.0 * crouch);
    // The pelvis drops as the knees bend: thigh and shank lengths (0.245 H each) times the
    // loss of vertical extent.
    const double H = model.skeleton().height();
    const double drop =
        0.245 * H * ((1.0 - std::cos(0.55 * knee * kDeg)) + (1.0 - std::cos(0.45 * knee * kDeg)));
    *root = Eigen::Vector3d(0.0, height - drop, 0.0);
  });
}

MotionClip withLeadIn(const KinematicModel& model, const MotionClip& clip, int frames) {
  if (frames <= 0 || clip.frames.empty()) return clip;
  MotionClip out;
  out.fps = clip.fps;
  const Pose rest = model.zeroPose();
  const Pose& first = clip.frames.front();
  const Eigen::Vector3d c0 = model.skeleton().joint(0).center;
  const Eigen::Vector3d p0 = rest.root * c0, p1 = first.root * c0;
  const Eigen::Quaterniond q0(rest.root.R), q1(first.root.R);
  for (int i = 0; i < frames; ++i) {
    const double u = static_cast<double>(i) / frames;
    const double s = u * u * (3.0 - 2.0 * u);  // smoothstep: no jump in speed at either end
    Pose p = rest;
    p.angles = (1.0 - s) * rest.angles + s * first.angles;
    const Eigen::Matrix3d R = q0.slerp(s, q1).toRotationMatrix();
    p.root = SE3(R, (1.0 - s) * p0 + s * p1 - R * c0);
    out.frames.push_back(p);
  }
  out.frames.insert(out.frames.end(), clip.frames.begin(), clip.frames.end());
  return out;
}

void centreClip(const KinematicModel& model, MotionClip* clip) {
  if (clip->frames.empty()) return;
  const Eigen::Vector3d c0 = model.skeleton().joint(0).center;
  const Eigen::Vector3d start = clip->frames.front().root * c0;
  for (Pose& p : clip->frames) {
    const Eigen::Vector3d now = p.root * c0;
    p.root.t -= Eigen::Vector3d(now.x() - start.x(), 0.0, now.z() - start.z());
  }
}

}  // namespace modelcap
