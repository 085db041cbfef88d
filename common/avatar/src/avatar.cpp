#include "modelcap/avatar/avatar.hpp"

#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap {
namespace {

constexpr uint8_t kNoJoint = 255;

constexpr std::pair<uint32_t, const char*> kFlagNames[] = {
    {kAvatarMissingView, "missing_view"},
    {kAvatarNoPerson, "no_person"},
    {kAvatarArmsOnBody, "arms_on_body"},
    {kAvatarLegsHidden, "legs_hidden"},
    {kAvatarStride, "stride"},
    {kAvatarFeaturesPartial, "features_partial"},
    {kAvatarViewsDisagree, "views_disagree"},
    {kAvatarPoorFit, "poor_fit"},
    {kAvatarObliqueView, "oblique_view"},
    {kAvatarBadView, "bad_view"},
    {kAvatarMeshFolds, "mesh_folds"},
};

msgs::Avatar::Status toProto(AvatarStatus s) {
  switch (s) {
    case AvatarStatus::kOk:
      return msgs::Avatar::STATUS_OK;
    case AvatarStatus::kPartial:
      return msgs::Avatar::STATUS_PARTIAL;
    case AvatarStatus::kFailed:
      return msgs::Avatar::STATUS_FAILED;
  }
  return msgs::Avatar::STATUS_UNSPECIFIED;
}

}  // namespace

const char* toString(AvatarStatus status) {
  switch (status) {
    case AvatarStatus::kOk:
      return "OK";
    case AvatarStatus::kPartial:
      return "PARTIAL";
    case AvatarStatus::kFailed:
      return "FAILED";
  }
  return "?";
}

std::string avatarFlagsToString(uint32_t flags) {
  std::vector<std::string> names;
  for (const auto& [bit, name] : kFlagNames) {
    if (flags & bit) names.emplace_back(name);
  }
  return names.empty() ? "none" : join(names, "|");
}

void applyAvatarLighting(const Avatar& avatar, RenderOptions* o) {
  if (avatar.lighting.estimated) {
    o->ambient = static_cast<float>(avatar.lighting.ambient);
    o->diffuse = static_cast<float>(1.0 - avatar.lighting.ambient);
    o->lightDirection = avatar.lighting.direction.cast<float>();
    o->lightInCameraFrame = true;
  } else {
    o->ambient = 1.0f;
    o->diffuse = 0.0f;
  }
}

Status validateAvatar(const Avatar& a) {
  if (!a.built()) {
    if (a.reason.empty()) return invalidArgument("avatar: FAILED without a reason");
    return Status::ok();
  }
  if (a.skeleton.size() == 0) return invalidArgument("avatar: no skeleton");
  if (a.mesh.numVertices() == 0 || a.mesh.numTriangles() == 0) {
    return invalidArgument("avatar: empty mesh");
  }
  if (a.mesh.normals.size() != a.mesh.positions.size()) {
    return invalidArgument("avatar: normals missing");
  }
  if (a.mesh.uvs.size() != a.mesh.positions.size()) return invalidArgument("avatar: UVs missing");
  if (!a.mesh.cornerUvs.empty() && a.mesh.cornerUvs.size() != a.mesh.triangles.size()) {
    return invalidArgument(str("avatar: ", a.mesh.cornerUvs.size(), " corner UV triples for ",
                               a.mesh.numTriangles(), " triangles"));
  }
  for (size_t t = 0; t < a.mesh.cornerUvs.size(); ++t) {
    for (const auto& uv : a.mesh.cornerUvs[t]) {
      if (!uv.allFinite() || uv.minCoeff() < 0 || uv.maxCoeff() > 1) {
        return invalidArgument(str("avatar: corner UV of triangle ", t, " outside [0,1]"));
      }
    }
  }
  MC_RETURN_IF_ERROR(validateAttributes(a.mesh, a.skeleton));
  const MeshTopology topo = analyzeTopology(a.mesh);
  if (!topo.closedManifold()) {
    return invalidArgument(str("avatar: the mesh is not a closed, consistently oriented manifold (",
                               topo.boundaryEdges, " boundary, ", topo.nonManifoldEdges,
                               " non-manifold, ", topo.inconsistentEdges, " flipped edges)"));
  }
  if (a.texture.empty() || a.texture.type() != CV_8UC3) {
    return invalidArgument("avatar: no BGR texture atlas");
  }
  return Status::ok();
}

msgs::Avatar toMessage(const Avatar& a, int pngCompression) {
  msgs::Avatar m;
  m.mutable_header()->set_stamp_ns(a.stampNs);
  m.mutable_header()->set_seq(a.seq);
  m.mutable_header()->set_frame_id("world");
  m.set_status(toProto(a.status));
  m.set_flags(a.flags);
  m.set_reason(a.reason);
  m.set_refined(a.refined);
  m.set_source(a.source);
  for (const auto& v : a.views) m.add_views(v);
  for (const auto& f : a.fits) {
    auto* o = m.add_fits();
    o->set_view(f.view);
    o->set_role(f.role);
    o->set_used(f.used);
    o->set_iou(f.iou);
  }
  if (!a.built()) return m;
  for (const auto& j : a.skeleton.joints()) {
    auto* o = m.add_joints();
    o->set_name(j.name);
    o->set_segment(j.segment);
    o->set_parent(j.parent);
    o->set_x(j.center.x());
    o->set_y(j.center.y());
    o->set_z(j.center.z());
  }
  for (const auto& s : a.skeleton.sites()) {
    auto* o = m.add_sites();
    o->set_name(s.name);
    o->set_joint(s.joint);
    o->set_x(s.position.x());
    o->set_y(s.position.y());
    o->set_z(s.position.z());
  }
  const TriMesh& mesh = a.mesh;
  const int nv = mesh.numVertices();
  m.set_vertex_count(static_cast<uint32_t>(nv));
  auto* pos = m.mutable_positions();
  auto* nor = m.mutable_normals();
  auto* uv = m.mutable_uvs();
  auto* w = m.mutable_skin_weights();
  pos->Reserve(3 * nv);
  nor->Reserve(3 * nv);
  uv->Reserve(2 * nv);
  w->Reserve(4 * nv);
  std::string segments(static_cast<size_t>(nv), '\0');
  std::string joints(static_cast<size_t>(4 * nv), static_cast<char>(kNoJoint));
  for (int i = 0; i < nv; ++i) {
    const size_t k = static_cast<size_t>(i);
    for (int c = 0; c < 3; ++c) {
      pos->Add(static_cast<float>(mesh.positions[k][c]));
      nor->Add(static_cast<float>(mesh.normals[k][c]));
    }
    uv->Add(static_cast<float>(mesh.uvs[k].x()));
    uv->Add(static_cast<float>(mesh.uvs[k].y()));
    segments[k] = static_cast<char>(mesh.segment[k]);
    for (int s = 0; s < 4; ++s) {
      const int j = mesh.skin[k].joint[static_cast<size_t>(s)];
      if (j >= 0) joints[4 * k + static_cast<size_t>(s)] = static_cast<char>(j);
      w->Add(j >= 0 ? mesh.skin[k].weight[static_cast<size_t>(s)] : 0.f);
    }
  }
  m.set_segments(std::move(segments));
  m.set_skin_joints(std::move(joints));
  auto* tri = m.mutable_triangles();
  tri->Reserve(3 * mesh.numTriangles());
  for (const auto& t : mesh.triangles) {
    for (int c = 0; c < 3; ++c) tri->Add(static_cast<uint32_t>(t[c]));
  }
  auto* cuv = m.mutable_corner_uvs();
  cuv->Reserve(6 * static_cast<int>(mesh.cornerUvs.size()));
  for (const auto& corners : mesh.cornerUvs) {
    for (const auto& c : corners) {
      cuv->Add(static_cast<float>(c.x()));
      cuv->Add(static_cast<float>(c.y()));
    }
  }
  if (a.lighting.estimated) {
    auto* l = m.mutable_lighting();
    l->set_estimated(true);
    l->set_ambient(a.lighting.ambient);
    l->set_direction_x(a.lighting.direction.x());
    l->set_direction_y(a.lighting.direction.y());
    l->set_direction_z(a.lighting.direction.z());
  }
  if (!a.texture.empty()) {
    std::vector<uchar> png;
    cv::imencode(".png", a.texture, png, {cv::IMWRITE_PNG_COMPRESSION, pngCompression});
    m.set_texture_png(png.data(), png.size());
    m.set_texture_width(static_cast<uint32_t>(a.texture.cols));
    m.set_texture_height(static_cast<uint32_t>(a.texture.rows));
  }
  return m;
}

Result<Avatar> fromMessage(const msgs::Avatar& m) {
  Avatar a;
  a.stampNs = m.header().stamp_ns();
  a.seq = m.header().seq();
  switch (m.status()) {
    case msgs::Avatar::STATUS_OK:
      a.status = AvatarStatus::kOk;
      break;
    case msgs::Avatar::STATUS_PARTIAL:
      a.status = AvatarStatus::kPartial;
      break;
    case msgs::Avatar::STATUS_FAILED:
      a.status = AvatarStatus::kFailed;
      break;
    default:
      return invalidArgument(
          str("avatar: status ", static_cast<int>(m.status()), " is not OK, PARTIAL or FAILED"));
  }
  a.flags = m.flags();
  a.reason = m.reason();
  a.refined = m.refined();
  a.source = m.source();
  a.views.assign(m.views().begin(), m.views().end());
  for (const auto& f : m.fits()) a.fits.push_back({f.view(), f.role(), f.used(), f.iou()});
  if (!a.built()) {
    if (a.reason.empty()) a.reason = "FAILED (no reason given)";
    return a;
  }

  // Skeleton: the H-Anim LOA 1 joints, by name, with the message's centres.
  Skeleton sk = Skeleton::capture();
  if (m.joints_size() != sk.size()) {
    return invalidArgument(
        str("avatar: ", m.joints_size(), " joints; the H-Anim skeleton has ", sk.size()));
  }
  std::map<std::string, Eigen::Vector3d> centres, sites;
  for (int i = 0; i < m.joints_size(); ++i) {
    const auto& j = m.joints(i);
    const auto idx = sk.indexOf(j.name());
    if (!idx || *idx != i) {
      return invalidArgument(
          str("avatar: joints[", i, "] is '", j.name(), "', expected '", sk.joint(i).name, "'"));
    }
    if (j.parent() != sk.joint(i).parent) {
      return invalidArgument(str("avatar: joint '", j.name(), "' has parent ", j.parent(),
                                 ", the H-Anim hierarchy has ", sk.joint(i).parent));
    }
    centres[j.name()] = Eigen::Vector3d(j.x(), j.y(), j.z());
  }
  // Every joint centre and site within a few metres of the origin (a person, in metres).
  constexpr double kReach = 20.0;
  for (const auto& [name, c] : centres) {
    if (!c.allFinite() || c.norm() > kReach) {
      return invalidArgument(
          str("avatar: joint '", name, "' is not at a finite place within ", kReach, " m"));
    }
  }
  for (const auto& s : m.sites()) {
    const auto idx = sk.siteIndexOf(s.name());
    if (!idx) return invalidArgument(str("avatar: unknown site '", s.name(), "'"));
    if (sites.count(s.name()))
      return invalidArgument(str("avatar: site '", s.name(), "' given twice"));
    if (s.joint() != sk.sites()[static_cast<size_t>(*idx)].joint) {
      return invalidArgument(str("avatar: site '", s.name(), "' is on joint ", s.joint(),
                                 ", the H-Anim skeleton has it on ",
                                 sk.sites()[static_cast<size_t>(*idx)].joint));
    }
    const Eigen::Vector3d p(s.x(), s.y(), s.z());
    if (!p.allFinite() || p.norm() > kReach) {
      return invalidArgument(
          str("avatar: site '", s.name(), "' is not at a finite place within ", kReach, " m"));
    }
    sites[s.name()] = p;
  }
  if (static_cast<int>(sites.size()) != static_cast<int>(sk.sites().size())) {
    return invalidArgument(
        str("avatar: ", sites.size(), " sites; the H-Anim skeleton has ", sk.sites().size()));
  }
  MC_RETURN_IF_ERROR(sk.setCenters(centres, false));
  MC_RETURN_IF_ERROR(sk.setSites(sites, true));
  a.skeleton = sk;

  const int nv = static_cast<int>(m.vertex_count());
  auto expect = [&](int64_t got, int64_t per, int64_t count, const char* field) -> Status {
    if (got != per * count) {
      return invalidArgument(str("avatar: ", field, " has ", got, " values, expected ", per * count,
                                 " (", per, " per ", field[0] == 't' ? "triangle" : "vertex", ")"));
    }
    return Status::ok();
  };
  if (nv <= 0) return invalidArgument("avatar: vertex_count is 0 in a built avatar");
  MC_RETURN_IF_ERROR(expect(m.positions_size(), 3, nv, "positions"));
  MC_RETURN_IF_ERROR(expect(m.normals_size(), 3, nv, "normals"));
  MC_RETURN_IF_ERROR(expect(m.uvs_size(), 2, nv, "uvs"));
  MC_RETURN_IF_ERROR(expect(m.skin_weights_size(), 4, nv, "skin_weights"));
  MC_RETURN_IF_ERROR(expect(static_cast<int>(m.segments().size()), 1, nv, "segments"));
  MC_RETURN_IF_ERROR(expect(static_cast<int>(m.skin_joints().size()), 4, nv, "skin_joints"));
  if (m.triangles_size() == 0 || m.triangles_size() % 3 != 0) {
    return invalidArgument(str("avatar: triangles has ", m.triangles_size(),
                               " indices, not a positive multiple of 3"));
  }
  const int nt = m.triangles_size() / 3;
  if (m.corner_uvs_size() != 0)
    MC_RETURN_IF_ERROR(expect(m.corner_uvs_size(), 6, nt, "triangles' corner_uvs"));

  TriMesh& mesh = a.mesh;
  mesh.positions.resize(static_cast<size_t>(nv));
  mesh.normals.resize(static_cast<size_t>(nv));
  mesh.uvs.resize(static_cast<size_t>(nv));
  mesh.segment.resize(static_cast<size_t>(nv));
  mesh.skin.resize(static_cast<size_t>(nv));
  for (int i = 0; i < nv; ++i) {
    const size_t k = static_cast<size_t>(i);
    mesh.positions[k] =
        Eigen::Vector3d(m.positions(3 * i), m.positions(3 * i + 1), m.positions(3 * i + 2));
    mesh.normals[k] = Eigen::Vector3d(m.normals(3 * i), m.normals(3 * i + 1), m.normals(3 * i + 2));
    mesh.uvs[k] = Eigen::Vector2d(m.uvs(2 * i), m.uvs(2 * i + 1));
    mesh.segment[k] = static_cast<uint8_t>(m.segments()[k]);
    for (int s = 0; s < 4; ++s) {
      const uint8_t j = static_cast<uint8_t>(m.skin_joints()[4 * k + static_cast<size_t>(s)]);
      mesh.skin[k].joint[static_cast<size_t>(s)] = j == kNoJoint ? -1 : j;
      mesh.skin[k].weight[static_cast<size_t>(s)] = j == kNoJoint ? 0.f : m.skin_weights(4 * i + s);
    }
  }
  for (int i = 0; i < nv; ++i) {
    const size_t k = static_cast<size_t>(i);
    if (!mesh.positions[k].allFinite() || mesh.positions[k].norm() > kReach) {
      return invalidArgument(
          str("avatar: vertex ", i, " is not at a finite place within ", kReach, " m"));
    }
    if (!mesh.normals[k].allFinite() || std::abs(mesh.normals[k].norm() - 1.0) > 1e-3) {
      return invalidArgument(str("avatar: the normal of vertex ", i, " is not a unit vector"));
    }
  }
  for (const auto& f : a.fits) {
    if (!std::isfinite(f.iou) || f.iou < 0 || f.iou > 1) {
      return invalidArgument(str("avatar: the fit of view '", f.view, "' is not an IoU in [0, 1]"));
    }
  }
  mesh.triangles.resize(static_cast<size_t>(nt));
  for (int t = 0; t < nt; ++t) {
    Eigen::Vector3i tri;
    for (int c = 0; c < 3; ++c) {
      const uint32_t v = m.triangles(3 * t + c);
      if (v >= static_cast<uint32_t>(nv)) {
        return invalidArgument(str("avatar: triangle ", t, " refers to vertex ", v, " of ", nv));
      }
      tri[c] = static_cast<int>(v);
    }
    mesh.triangles[static_cast<size_t>(t)] = tri;
  }
  if (m.corner_uvs_size() != 0) {
    mesh.cornerUvs.resize(static_cast<size_t>(nt));
    for (int t = 0; t < nt; ++t) {
      for (int c = 0; c < 3; ++c) {
        mesh.cornerUvs[static_cast<size_t>(t)][static_cast<size_t>(c)] =
            Eigen::Vector2d(m.corner_uvs(6 * t + 2 * c), m.corner_uvs(6 * t + 2 * c + 1));
      }
    }
  }
  if (m.lighting().estimated()) {
    const auto& l = m.lighting();
    const Eigen::Vector3d d(l.direction_x(), l.direction_y(), l.direction_z());
    if (!(l.ambient() >= 0 && l.ambient() <= 1) || !d.allFinite() || d.norm() < 1e-6) {
      return invalidArgument("avatar: lighting needs an ambient share in [0, 1] and a direction");
    }
    a.lighting.estimated = true;
    a.lighting.ambient = l.ambient();
    a.lighting.direction = d.normalized();
  }
  if (m.texture_png().empty()) return invalidArgument("avatar: texture_png is empty");
  const std::vector<uchar> png(m.texture_png().begin(), m.texture_png().end());
  a.texture = cv::imdecode(png, cv::IMREAD_COLOR);
  if (a.texture.empty()) return invalidArgument("avatar: texture_png does not decode as a PNG");
  if (a.texture.cols != static_cast<int>(m.texture_width()) ||
      a.texture.rows != static_cast<int>(m.texture_height())) {
    return invalidArgument(str("avatar: the texture is ", a.texture.cols, "x", a.texture.rows,
                               ", texture_width/height say ", m.texture_width(), "x",
                               m.texture_height()));
  }
  MC_RETURN_IF_ERROR(validateAvatar(a));
  return a;
}

Status writeAvatarFile(const std::string& path, const Avatar& avatar) {
  std::string bytes;
  if (!toMessage(avatar).SerializeToString(&bytes)) {
    return internalError(str(path, ": the avatar could not be serialized"));
  }
  return writeFileAtomic(path, bytes);
}

Result<Avatar> readAvatarFile(const std::string& given) {
  // 'modelcap avatar build' writes a directory; its avatar.binpb is what is meant.
  std::error_code ec;
  const std::string path = std::filesystem::is_directory(given, ec)
                               ? (std::filesystem::path(given) / "avatar.binpb").string()
                               : given;
  if (!std::filesystem::exists(path, ec)) {
    return notFound(str(path,
                        ": no such file; give the avatar.binpb that 'modelcap avatar "
                        "build' wrote (or its output directory)"));
  }
  auto bytes = readFile(path);
  if (!bytes.isOk()) return bytes.status();
  if (bytes->empty()) {
    return invalidArgument(str(path, ": the file is empty; build the avatar again"));
  }
  if (bytes->rfind("\x89MCAP", 0) == 0) {
    return invalidArgument(str(path,
                               ": an MCAP recording, not an avatar; give the avatar.binpb that "
                               "'modelcap avatar build' wrote (poses go to --motion)"));
  }
  msgs::Avatar m;
  if (!m.ParseFromString(*bytes)) {
    return invalidArgument(str(path,
                               ": not a modelcap.msgs.Avatar message (does not parse); "
                               "give the avatar.binpb that 'modelcap avatar build' wrote"));
  }
  auto a = fromMessage(m);
  if (!a.isOk()) return invalidArgument(str(path, ": ", a.status().message()));
  return a;
}

}  // namespace modelcap
