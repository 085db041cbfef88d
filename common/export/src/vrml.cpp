// VRML97 H-Anim 1.1: the paper's own format.
#include <cmath>
#include <functional>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/export/export.hpp"

namespace modelcap {
namespace {

// The H-Anim 1.1 PROTO interfaces (the specification's fields and defaults), with Transform
// and Group bodies that give them their meaning in any VRML97 browser.
constexpr const char* kProtos = R"(PROTO Joint [
  exposedField SFVec3f center 0 0 0
  exposedField MFNode children []
  exposedField MFFloat llimit []
  exposedField SFRotation limitOrientation 0 0 1 0
  exposedField SFString name ""
  exposedField SFRotation rotation 0 0 1 0
  exposedField SFVec3f scale 1 1 1
  exposedField SFRotation scaleOrientation 0 0 1 0
  exposedField MFFloat stiffness [0 0 0]
  exposedField SFVec3f translation 0 0 0
  exposedField MFFloat ulimit []
]
{
  Transform {
    children IS children
    translation IS translation
    rotation IS rotation
    scale IS scale
    scaleOrientation IS scaleOrientation
    center IS center
  }
}

PROTO Segment [
  field SFVec3f bboxCenter 0 0 0
  field SFVec3f bboxSize -1 -1 -1
  exposedField SFVec3f centerOfMass 0 0 0
  exposedField MFNode children []
  exposedField SFNode coord NULL
  exposedField MFNode displacers []
  exposedField SFFloat mass 0
  exposedField MFFloat momentsOfInertia [0 0 0 0 0 0 0 0 0]
  exposedField SFString name ""
  eventIn MFNode addChildren
  eventIn MFNode removeChildren
]
{
  Group {
    addChildren IS addChildren
    bboxCenter IS bboxCenter
    bboxSize IS bboxSize
    children IS children
    removeChildren IS removeChildren
  }
}

PROTO Site [
  eventIn MFNode addChildren
  eventIn MFNode removeChildren
  exposedField MFNode children []
  exposedField SFString name ""
  exposedField SFVec3f center 0 0 0
  exposedField SFRotation rotation 0 0 1 0
  exposedField SFVec3f scale 1 1 1
  exposedField SFRotation scaleOrientation 0 0 1 0
  exposedField SFVec3f translation 0 0 0
  field SFVec3f bboxCenter 0 0 0
  field SFVec3f bboxSize -1 -1 -1
]
{
  Transform {
    addChildren IS addChildren
    bboxCenter IS bboxCenter
    bboxSize IS bboxSize
    center IS center
    children IS children
    removeChildren IS removeChildren
    rotation IS rotation
    scale IS scale
    scaleOrientation IS scaleOrientation
    translation IS translation
  }
}

PROTO Humanoid [
  field SFVec3f bboxCenter 0 0 0
  field SFVec3f bboxSize -1 -1 -1
  exposedField SFVec3f center 0 0 0
  exposedField MFNode humanoidBody []
  exposedField MFString info []
  exposedField MFNode joints []
  exposedField SFString name ""
  exposedField SFRotation rotation 0 0 1 0
  exposedField SFVec3f scale 1 1 1
  exposedField SFRotation scaleOrientation 0 0 1 0
  exposedField MFNode segments []
  exposedField MFNode sites []
  exposedField SFVec3f translation 0 0 0
  exposedField SFString version "1.1"
  exposedField MFNode viewpoints []
]
{
  Transform {
    bboxCenter IS bboxCenter
    bboxSize IS bboxSize
    center IS center
    rotation IS rotation
    scale IS scale
    scaleOrientation IS scaleOrientation
    translation IS translation
    children [
      Group { children IS viewpoints }
      Group { children IS humanoidBody }
    ]
  }
}
)";

std::string num(double v) {
  if (std::abs(v) < 5e-7) return "0";
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}
std::string vec(const Eigen::Vector3d& v) {
  return num(v.x()) + " " + num(v.y()) + " " + num(v.z());
}
std::string axisAngle(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  if (std::abs(aa.angle()) < 1e-9) return "0 0 1 0";
  return vec(aa.axis()) + " " + num(aa.angle());
}
// One Humanoid (and its interpolators) into `w`. DEF names are `prefix` + H-Anim's "hanim_"
// and the joint or segment name (a scene gives each avatar its own prefix); the Humanoid stands
// at `offset`.
Status writeHumanoid(std::ostream& w, const Avatar& avatar, const JointAnimation* motion,
                     const std::string& humanoidName, const std::string& texture,
                     const std::string& prefix, const Eigen::Vector3d& offset) {
  MC_RETURN_IF_ERROR(checkExportable(avatar));
  auto def = [&](const std::string& name) { return prefix + "hanim_" + name; };
  const Skeleton& sk = avatar.skeleton;
  const TriMesh& mesh = avatar.mesh;
  const int nj = sk.size();
  if (motion && motion->frames() > 0 && static_cast<int>(motion->rotation.front().size()) != nj) {
    return invalidArgument(
        str("VRML: the motion has ", motion->rotation.front().size(), " joints, the avatar ", nj));
  }
  // Each triangle to the segment most of its corners belong to (ties: the first corner's).
  std::vector<std::vector<int>> trianglesOf(static_cast<size_t>(nj));
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    const int a = mesh.segment[static_cast<size_t>(tri[0])],
              b = mesh.segment[static_cast<size_t>(tri[1])],
              c = mesh.segment[static_cast<size_t>(tri[2])];
    const int seg = (b == c) ? b : a;
    trianglesOf[static_cast<size_t>(seg)].push_back(static_cast<int>(t));
  }
  std::map<int, std::vector<int>> sitesOf;
  for (size_t s = 0; s < sk.sites().size(); ++s)
    sitesOf[sk.sites()[s].joint].push_back(static_cast<int>(s));

  const std::string appearance =
      avatar.lighting.estimated ? "Appearance { material Material { diffuseColor 1 1 1 } texture "
                                  "DEF " +
                                      prefix + "atlas ImageTexture { url \"" + texture + "\" } }"
                                : "Appearance { texture DEF " + prefix +
                                      "atlas ImageTexture { url \"" + texture + "\" } }";
  bool appearanceDefined = false;
  std::vector<std::string> segmentNames;

  auto writeSegment = [&](int j, const std::string& indent) {
    const auto& tris = trianglesOf[static_cast<size_t>(j)];
    const std::string& name = sk.joint(j).segment;
    if (name.empty()) return;
    segmentNames.push_back(name);
    w << indent << "DEF " << def(name) << " Segment {\n" << indent << "  name \"" << name << "\"\n";
    w << indent << "  children [\n";
    if (!tris.empty()) {
      std::map<int, int> local;
      std::vector<int> order;
      for (int t : tris) {
        for (int k = 0; k < 3; ++k) {
          const int v = mesh.triangles[static_cast<size_t>(t)][k];
          if (local.emplace(v, static_cast<int>(order.size())).second) order.push_back(v);
        }
      }
      w << indent << "    Shape {\n" << indent << "      appearance ";
      if (appearanceDefined) {
        w << "USE " << prefix << "avatar_look\n";
      } else {
        w << "DEF " << prefix << "avatar_look " << appearance << "\n";
        appearanceDefined = true;
      }
      w << indent << "      geometry IndexedFaceSet {\n"
        << indent << "        solid TRUE\n"
        << indent << "        creaseAngle 1.6\n"
        << indent << "        coord DEF " << def(name) << "_coord Coordinate { point [\n";
      for (int v : order)
        w << indent << "          " << vec(mesh.positions[static_cast<size_t>(v)]) << ",\n";
      w << indent << "        ] }\n" << indent << "        coordIndex [\n";
      for (int t : tris) {
        const auto& tri = mesh.triangles[static_cast<size_t>(t)];
        w << indent << "          " << local[tri[0]] << " " << local[tri[1]] << " " << local[tri[2]]
          << " -1,\n";
      }
      w << indent << "        ]\n" << indent << "        texCoord TextureCoordinate { point [\n";
      for (int t : tris) {
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector2d uv =
              mesh.cornerUvs.empty()
                  ? mesh.uvs[static_cast<size_t>(mesh.triangles[static_cast<size_t>(t)][k])]
                  : mesh.cornerUvs[static_cast<size_t>(t)][static_cast<size_t>(k)];
          w << indent << "          " << num(uv.x()) << " " << num(1.0 - uv.y()) << ",\n";  // t up
        }
      }
      w << indent << "        ] }\n" << indent << "        texCoordIndex [\n";
      for (size_t k = 0; k < tris.size(); ++k) {
        w << indent << "          " << 3 * k << " " << 3 * k + 1 << " " << 3 * k + 2 << " -1,\n";
      }
      w << indent << "        ]\n" << indent << "      }\n" << indent << "    }\n";
    }
    for (int s : sitesOf[j]) {
      const Site& site = sk.sites()[static_cast<size_t>(s)];
      w << indent << "    DEF " << def(site.name) << " Site { name \"" << site.name
        << "\" translation " << vec(site.position) << " }\n";
    }
    w << indent << "  ]\n" << indent << "}\n";
  };

  std::function<void(int, const std::string&)> writeJoint = [&](int j, const std::string& indent) {
    const Joint& jt = sk.joint(j);
    w << indent << "DEF " << def(jt.name) << " Joint {\n"
      << indent << "  name \"" << jt.name << "\"\n"
      << indent << "  center " << vec(jt.center) << "\n"
      << indent << "  children [\n";
    writeSegment(j, indent + "    ");
    for (int c : sk.children(j)) writeJoint(c, indent + "    ");
    w << indent << "  ]\n" << indent << "}\n";
  };

  const Aabb box = boundingBox(mesh);
  const Eigen::Vector3d mid = 0.5 * (box.min + box.max);
  const double reach = 1.6 * std::max(box.size().y(), 0.5);
  w << "DEF " << prefix << "HumanoidNode Humanoid {\n  name \"" << humanoidName
    << "\"\n  version \"1.1\"\n"
    << "  translation " << vec(offset) << "\n"
    << "  info [ \"authorName=modelcap\" \"usageRestrictions=the person's own\" ]\n"
    << "  humanoidBody [\n";
  writeJoint(0, "    ");
  w << "  ]\n  joints [";
  for (int j = 0; j < nj; ++j) w << " USE " << def(sk.joint(j).name);
  w << " ]\n  segments [";
  for (const auto& s : segmentNames) w << " USE " << def(s);
  w << " ]\n  sites [";
  for (const auto& s : sk.sites()) w << " USE " << def(s.name);
  w << " ]\n  viewpoints [\n"
    << "    DEF " << prefix << "front_view Viewpoint { description \"front\" position "
    << vec(mid + Eigen::Vector3d(0, 0, reach)) << " orientation 0 0 1 0 }\n"
    << "    DEF " << prefix << "side_view Viewpoint { description \"left side\" position "
    << vec(mid + Eigen::Vector3d(reach, 0, 0)) << " orientation 0 1 0 1.5708 }\n"
    << "  ]\n}\n";

  if (motion && motion->frames() > 1) {
    const int nf = motion->frames();
    const double duration = (nf - 1) / motion->fps;
    w << "\nDEF " << prefix << "motion_clock TimeSensor { cycleInterval " << num(duration)
      << " loop TRUE }\n";
    std::ostringstream keys;
    for (int f = 0; f < nf; ++f) keys << (f ? " " : "") << num(static_cast<double>(f) / (nf - 1));
    for (int j = 0; j < nj; ++j) {
      const std::string n = sk.joint(j).name;
      w << "DEF " << prefix << "rot_" << n << " OrientationInterpolator {\n  key [ " << keys.str()
        << " ]\n  keyValue [";
      for (int f = 0; f < nf; ++f) {
        w << (f ? ", " : " ")
          << axisAngle(motion->rotation[static_cast<size_t>(f)][static_cast<size_t>(j)]);
      }
      w << " ]\n}\nROUTE " << prefix << "motion_clock.fraction_changed TO " << prefix << "rot_" << n
        << ".set_fraction\n"
        << "ROUTE " << prefix << "rot_" << n << ".value_changed TO " << def(n) << ".set_rotation\n";
    }
    const Eigen::Vector3d c0 = sk.joint(0).center;
    w << "DEF " << prefix << "pos_HumanoidRoot PositionInterpolator {\n  key [ " << keys.str()
      << " ]\n  keyValue [";
    for (int f = 0; f < nf; ++f)
      w << (f ? ", " : " ") << vec(motion->rootPosition[static_cast<size_t>(f)] - c0);
    w << " ]\n}\nROUTE " << prefix << "motion_clock.fraction_changed TO " << prefix
      << "pos_HumanoidRoot.set_fraction\n"
      << "ROUTE " << prefix << "pos_HumanoidRoot.value_changed TO " << def(sk.joint(0).name)
      << ".set_translation\n";
  }
  return Status::ok();
}

void writeHeader(std::ostream& w, const std::string& title) {
  w << "#VRML V2.0 utf8\n"
    << "# modelcap avatar (H-Anim 1.1, VRML97): metres, +Y up, facing +Z; the rest pose is the\n"
    << "# capture pose. Joints rotate about their centres (the rest joint centres).\n\n"
    << kProtos << "\n"
    << "WorldInfo { title \"" << title << "\" info [ \"made by modelcap from its cameras\" ] }\n"
    << "NavigationInfo { type [ \"EXAMINE\" \"ANY\" ] headlight TRUE }\n"
    << "Background { skyColor [ 0.25 0.25 0.27 ] }\n\n";
}

}  // namespace

Result<std::string> vrmlText(const Avatar& avatar, const JointAnimation* motion,
                             const VrmlOptions& o) {
  std::ostringstream w;
  writeHeader(w, o.name);
  MC_RETURN_IF_ERROR(writeHumanoid(w, avatar, motion, o.name,
                                   o.textureFile.empty() ? "texture.png" : o.textureFile, "",
                                   Eigen::Vector3d::Zero()));
  return w.str();
}

Result<std::string> sceneVrmlText(const std::vector<SceneAvatar>& avatars,
                                  const std::vector<std::string>& textures, const VrmlOptions& o) {
  if (avatars.empty() || textures.size() != avatars.size()) {
    return invalidArgument("VRML scene: one texture file per avatar, at least one avatar");
  }
  std::ostringstream w;
  writeHeader(w, o.name);
  for (size_t i = 0; i < avatars.size(); ++i) {
    if (!avatars[i].avatar) return invalidArgument("VRML scene: an avatar is missing");
    Status s = writeHumanoid(w, *avatars[i].avatar, avatars[i].motion, str(o.name, "_", i + 1),
                             textures[i], str("a", i + 1, "_"), avatars[i].offset);
    if (!s.isOk()) return invalidArgument(str("avatar ", i + 1, ": ", s.message()));
    w << "\n";
  }
  return w.str();
}

Status writeVrml(const std::string& path, const Avatar& avatar, const JointAnimation* motion,
                 const VrmlOptions& o) {
  VrmlOptions opt = o;
  std::string stem = endsWith(path, ".wrl") ? path.substr(0, path.size() - 4) : path;
  const auto slash = stem.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "" : stem.substr(0, slash + 1);
  if (opt.textureFile.empty())
    opt.textureFile = (slash == std::string::npos ? stem : stem.substr(slash + 1)) + "_texture.png";
  auto text = vrmlText(avatar, motion, opt);
  if (!text.isOk()) return text.status();
  std::vector<uchar> png;
  if (!cv::imencode(".png", avatar.texture, png))
    return internalError("VRML: the atlas does not encode as PNG");
  MC_RETURN_IF_ERROR(writeFileAtomic(dir + opt.textureFile, std::string(png.begin(), png.end())));
  return writeFileAtomic(path, *text);
}

Status writeScene(const std::string& path, const std::vector<SceneAvatar>& avatars) {
  if (endsWith(path, ".glb")) {
    auto bytes = sceneGlbBytes(avatars);
    if (!bytes.isOk()) return bytes.status();
    return writeFileAtomic(path, *bytes);
  }
  if (!endsWith(path, ".wrl"))
    return invalidArgument(str(path, ": a scene is written as .glb or .wrl"));
  const std::string stem = path.substr(0, path.size() - 4);
  const auto slash = stem.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "" : stem.substr(0, slash + 1);
  const std::string base = slash == std::string::npos ? stem : stem.substr(slash + 1);
  std::vector<std::string> textures;
  for (size_t i = 0; i < avatars.size(); ++i)
    textures.push_back(str(base, "_texture_", i + 1, ".png"));
  auto text = sceneVrmlText(avatars, textures);
  if (!text.isOk()) return text.status();
  for (size_t i = 0; i < avatars.size(); ++i) {
    std::vector<uchar> png;
    if (!cv::imencode(".png", avatars[i].avatar->texture, png))
      return internalError("VRML: an atlas does not encode");
    MC_RETURN_IF_ERROR(writeFileAtomic(dir + textures[i], std::string(png.begin(), png.end())));
  }
  return writeFileAtomic(path, *text);
}

}  // namespace modelcap
