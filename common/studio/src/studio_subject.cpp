#include "modelcap/studio/studio_subject.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "modelcap/body/se3.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

// splitmix64: a portable, seedable generator (std distributions differ between libraries).
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform(double lo, double hi) {
    return lo + (hi - lo) * (next() >> 11) * (1.0 / 9007199254740992.0);
  }
};

constexpr int kCells = 4;  // texture atlas: 4x4 cells, one per segment
constexpr int kCellPx = 64;

cv::Vec3b jitter(Rng& rng, cv::Vec3b c, int amount) {
  cv::Vec3b out;
  for (int i = 0; i < 3; ++i)
    out[i] = static_cast<uchar>(std::clamp(int(c[i]) + int(rng.uniform(-amount, amount)), 0, 255));
  return out;
}

// Adds an ellipsoid around the segment axis from `a` to `b` (radii rx lateral, rz sagittal,
// semi-length along the axis = |b-a|/2 * stretch), labelled `joint`, UVs in its atlas cell.
void addEllipsoid(StudioSubject* s, int joint, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                  double rx, double rz, double stretch) {
  constexpr int kRings = 14, kSegs = 20;
  const Eigen::Vector3d c = 0.5 * (a + b);
  Eigen::Vector3d axis = b - a;
  const double half = 0.5 * axis.norm() * stretch;
  axis.normalize();
  // Frame: y along the axis, x as close to world +X as possible, z = x cross y.
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - axis * axis.x();
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitZ() - axis * axis.z();
  x.normalize();
  const Eigen::Vector3d z = x.cross(axis);
  const int cell = joint - 1;
  const double u0 = (cell % kCells) / double(kCells), v0 = (cell / kCells) / double(kCells);
  const double cw = 1.0 / kCells, inset = 2.0 / (kCells * kCellPx);
  const int base = static_cast<int>(s->positions.size());
  for (int r = 0; r <= kRings; ++r) {
    const double th = M_PI * r / kRings;  // 0 at the b end
    for (int k = 0; k <= kSegs; ++k) {
      const double ph = 2.0 * M_PI * k / kSegs;
      const Eigen::Vector3d p = c + axis * (half * std::cos(th)) +
                                x * (rx * std::sin(th) * std::sin(ph)) +
                                z * (rz * std::sin(th) * std::cos(ph));
      s->positions.push_back(p);
      s->uvs.emplace_back(u0 + inset + (cw - 2 * inset) * (k / double(kSegs)),
                          v0 + inset + (cw - 2 * inset) * (r / double(kRings)));
      s->segment.push_back(joint);
      s->skinJoints.push_back({joint, -1, -1, -1});
      s->skinWeights.push_back({1.f, 0.f, 0.f, 0.f});
    }
  }
  const int row = kSegs + 1;
  for (int r = 0; r < kRings; ++r)
    for (int k = 0; k < kSegs; ++k) {
      const int i00 = base + r * row + k, i01 = i00 + 1, i10 = i00 + row, i11 = i10 + 1;
      // Counter-clockwise from outside: the ring index runs from the b end towards a.
      if (r != 0) s->triangles.emplace_back(i00, i10, i01);
      if (r != kRings - 1) s->triangles.emplace_back(i01, i10, i11);
    }
}

void paintCell(cv::Mat& tex, int joint, cv::Vec3b base, cv::Vec3b stripe, int period) {
  const int cell = joint - 1;
  const int x0 = (cell % kCells) * kCellPx, y0 = (cell / kCells) * kCellPx;
  for (int y = 0; y < kCellPx; ++y)
    for (int x = 0; x < kCellPx; ++x)
      tex.at<cv::Vec3b>(y0 + y, x0 + x) = (period > 0 && ((y / period) % 2 == 1)) ? stripe : base;
}

}  // namespace

Status StudioSubject::validate() const {
  const size_t n = positions.size();
  if (n == 0 || triangles.empty()) return invalidArgument("subject: empty mesh");
  if (uvs.size() != n || segment.size() != n || skinJoints.size() != n || skinWeights.size() != n)
    return invalidArgument("subject: per-vertex arrays differ in size");
  for (const auto& t : triangles)
    for (int i = 0; i < 3; ++i)
      if (t[i] < 0 || t[i] >= static_cast<int>(n))
        return invalidArgument("subject: triangle index out of range");
  for (int j : segment)
    if (j < 1 || j >= skeleton.size())
      return invalidArgument("subject: segment label out of range");
  if (texture.empty() || texture.type() != CV_8UC3)
    return invalidArgument("subject: texture must be CV_8UC3");
  return Status::ok();
}

Result<StudioSubject> makeEllipsoidSubject(uint64_t seed) {
  Rng rng{seed * 0x2545F4914F6CDD1DULL + 17};
  StudioSubject s;
  s.seed = seed;
  s.source = "studio-ellipsoids";
  const double height = rng.uniform(1.60, 1.90);
  const double girth = rng.uniform(0.85, 1.20);
  s.skeleton = Skeleton::capture(height);
  const Skeleton& sk = s.skeleton;
  auto J = [&](const char* name) { return *sk.indexOf(name); };
  auto C = [&](const char* name) { return sk.joint(J(name)).center; };
  auto S = [&](const char* name) {
    return sk.sites()[static_cast<size_t>(*sk.siteIndexOf(name))].position;
  };
  const double H = height / 1.75 * girth;

  // Texture: skin, shirt and trousers colours from the seed, stripes on the shirt.
  const cv::Vec3b skin = jitter(rng, {120, 150, 200}, 25);
  const cv::Vec3b shirt = jitter(rng, {60, 160, 60}, 60);  // never blue-screen blue
  const cv::Vec3b shirt2 = jitter(rng, {40, 60, 200}, 40);
  const cv::Vec3b trousers = jitter(rng, {60, 60, 70}, 30);
  const cv::Vec3b shoes = {30, 30, 30};
  s.texture = cv::Mat(kCells * kCellPx, kCells * kCellPx, CV_8UC3, cv::Scalar(128, 128, 128));

  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  // Pelvis and trunk.
  {
    const Eigen::Vector3d hipMid = 0.5 * (C("l_hip") + C("r_hip"));
    addEllipsoid(&s, J("sacroiliac"), hipMid - up * 0.09 * H, C("vl5") + up * 0.02, 0.17 * H,
                 0.11 * H, 1.15);
    paintCell(s.texture, J("sacroiliac"), trousers, trousers, 0);
    addEllipsoid(&s, J("vl5"), C("vl5") - up * 0.03, C("vc4") - up * 0.01, 0.17 * H, 0.11 * H,
                 1.05);
    paintCell(s.texture, J("vl5"), shirt, shirt2, 8);
    addEllipsoid(&s, J("vc4"), C("vc4") - up * 0.03, C("skullbase") + up * 0.01, 0.055 * H,
                 0.055 * H, 1.2);
    paintCell(s.texture, J("vc4"), skin, skin, 0);
    addEllipsoid(&s, J("skullbase"), C("skullbase") - up * 0.02, S("skull_tip"),
                 0.085 * height / 1.75, 0.10 * height / 1.75, 1.0);
    paintCell(s.texture, J("skullbase"), skin, jitter(rng, {40, 50, 70}, 20), 0);
  }
  for (const char* side : {"l", "r"}) {
    auto N = [&](const char* part) { return str(side, "_", part); };
    auto CJ = [&](const std::string& n) { return C(n.c_str()); };
    auto JJ = [&](const std::string& n) { return J(n.c_str()); };
    addEllipsoid(&s, JJ(N("shoulder")), CJ(N("shoulder")), CJ(N("elbow")), 0.050 * H, 0.050 * H,
                 1.15);
    paintCell(s.texture, JJ(N("shoulder")), shirt, shirt2, 8);
    addEllipsoid(&s, JJ(N("elbow")), CJ(N("elbow")), CJ(N("wrist")), 0.040 * H, 0.040 * H, 1.1);
    paintCell(s.texture, JJ(N("elbow")), skin, skin, 0);
    addEllipsoid(&s, JJ(N("wrist")), CJ(N("wrist")), S(N("hand_tip").c_str()), 0.045, 0.022, 1.0);
    paintCell(s.texture, JJ(N("wrist")), skin, skin, 0);
    addEllipsoid(&s, JJ(N("hip")), CJ(N("hip")) + up * 0.03, CJ(N("knee")), 0.075 * H, 0.075 * H,
                 1.1);
    paintCell(s.texture, JJ(N("hip")), trousers, trousers, 0);
    addEllipsoid(&s, JJ(N("knee")), CJ(N("knee")), CJ(N("ankle")), 0.055 * H, 0.055 * H, 1.05);
    paintCell(s.texture, JJ(N("knee")), trousers, trousers, 0);
    const Eigen::Vector3d heel = S(N("heel").c_str()), toe = S(N("forefoot_tip").c_str());
    addEllipsoid(&s, JJ(N("ankle")), heel + up * 0.04, toe + up * 0.03, 0.045, 0.04, 1.0);
    paintCell(s.texture, JJ(N("ankle")), shoes, shoes, 0);
  }

  // Landmarks (paper §2.3): extremities and key points.
  auto add = [&](const std::string& name, const std::string& joint, const Eigen::Vector3d& p) {
    s.landmarks.push_back({name, J(joint.c_str()), p});
  };
  add("head_top", "skullbase", S("skull_tip"));
  add("l_hand_tip", "l_wrist", S("l_hand_tip"));
  add("r_hand_tip", "r_wrist", S("r_hand_tip"));
  add("l_foot", "l_ankle", S("l_forefoot_tip"));
  add("r_foot", "r_ankle", S("r_forefoot_tip"));
  add("l_heel", "l_ankle", S("l_heel"));
  add("r_heel", "r_ankle", S("r_heel"));
  for (const char* side : {"l", "r"}) {
    const double sx = side[0] == 'l' ? 1.0 : -1.0;
    Eigen::Vector3d p = C(str(side, "_shoulder").c_str());
    p.x() = sx * 0.15 * H;  // the trunk's side surface
    p.y() -= 0.08 * height / 1.75;
    add(str(side, "_armpit"), "vl5", p);
  }
  {
    Eigen::Vector3d p = 0.5 * (C("l_hip") + C("r_hip"));
    p.y() -= 0.09 * H;
    add("crotch", "sacroiliac", p);
  }
  MC_RETURN_IF_ERROR(s.validate());
  return s;
}

Result<StudioSubject> makeStudioSubject(uint64_t seed, const std::string& model) {
  if (model == "body") return makeBodySubject(seed);
  if (model == "ellipsoids") return makeEllipsoidSubject(seed);
  return invalidArgument(str("subject model '", model, "': expected body or ellipsoids"));
}

std::vector<Eigen::Vector3d> poseVertices(const StudioSubject& subject, const FkResult& fk) {
  std::vector<Eigen::Vector3d> out(subject.positions.size());
  for (size_t i = 0; i < out.size(); ++i) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) {
      const int j = subject.skinJoints[i][static_cast<size_t>(k)];
      if (j < 0) continue;
      p += double(subject.skinWeights[i][static_cast<size_t>(k)]) *
           (fk.world_T_segment[static_cast<size_t>(j)] * subject.positions[i]);
    }
    out[i] = p;
  }
  return out;
}

std::vector<Eigen::Vector3d> poseLandmarks(const StudioSubject& subject, const FkResult& fk) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& l : subject.landmarks) {
    if (l.skinJoints[0] < 0) {
      out.push_back(fk.world_T_segment[static_cast<size_t>(l.joint)] * l.rest);
      continue;
    }
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < 4; ++k)
      if (l.skinJoints[k] >= 0)
        p += double(l.skinWeights[k]) *
             (fk.world_T_segment[static_cast<size_t>(l.skinJoints[k])] * l.rest);
    out.push_back(p);
  }
  return out;
}

void toRenderMesh(const StudioSubject& subject, const std::vector<Eigen::Vector3d>& positions,
                  RenderMesh* out) {
  out->positions.resize(positions.size());
  for (size_t i = 0; i < positions.size(); ++i) out->positions[i] = positions[i].cast<float>();
  out->triangles = subject.triangles;
  out->normals.clear();
  out->uvs.resize(subject.uvs.size());
  for (size_t i = 0; i < subject.uvs.size(); ++i) out->uvs[i] = subject.uvs[i].cast<float>();
  if (out->textures.empty()) out->textures = {subject.texture};
  out->triangleTexture.clear();
  out->vertexColours.clear();
  out->triangleLabels.clear();
  out->vertexLabels.resize(subject.segment.size());
  for (size_t i = 0; i < subject.segment.size(); ++i)
    out->vertexLabels[i] = static_cast<uint8_t>(subject.segment[i]);
}

Status writeSubjectObj(const std::string& objPath, const std::string& mtlName,
                       const std::string& textureFile, const StudioSubject& subject) {
  std::ostringstream o;
  o.precision(9);
  o << "# modelcap studio subject seed " << subject.seed << " (" << subject.source << ")\n"
    << "# metres, +Y up, facing +Z; groups = H-Anim segments\n"
    << "mtllib " << mtlName << "\n";
  for (const auto& p : subject.positions)
    o << "v " << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  // OBJ's vt has v pointing up the image.
  for (const auto& t : subject.uvs) o << "vt " << t.x() << ' ' << 1.0 - t.y() << '\n';
  o << "usemtl subject\n";
  // One group per segment: triangles ordered by their segment (stable, so deterministic).
  std::vector<size_t> order(subject.triangles.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto seg = [&](size_t t) {
    return subject.segment[static_cast<size_t>(subject.triangles[t][0])];
  };
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return seg(a) < seg(b); });
  int group = -1;
  for (size_t k : order) {
    const auto& t = subject.triangles[k];
    const int g = seg(k);
    if (g != group) {
      group = g;
      o << "g " << subject.skeleton.joint(g).segment << '\n';
    }
    o << "f " << t[0] + 1 << '/' << t[0] + 1 << ' ' << t[1] + 1 << '/' << t[1] + 1 << ' '
      << t[2] + 1 << '/' << t[2] + 1 << '\n';
  }
  MC_RETURN_IF_ERROR(writeFileAtomic(objPath, o.str()));
  const std::string mtlPath = (objPath.substr(0, objPath.find_last_of('/') + 1)) + mtlName;
  return writeFileAtomic(mtlPath,
                         str("newmtl subject\nKa 1 1 1\nKd 1 1 1\nmap_Kd ", textureFile, "\n"));
}

}  // namespace modelcap
