// glTF 2.0 binary (.glb) of a skinned, textured avatar and its animation.
#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/export/export.hpp"

namespace modelcap {
namespace {

using Json = nlohmann::json;

constexpr int kFloat = 5126, kUnsignedShort = 5123, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

// The BIN chunk: buffer views appended 4-byte aligned.
class BinBuilder {
 public:
  int add(const void* data, size_t bytes, int target = 0) {
    while (bin_.size() % 4) bin_.push_back('\0');
    Json v{{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", bytes}};
    if (target) v["target"] = target;
    bin_.append(static_cast<const char*>(data), bytes);
    views_.push_back(v);
    return static_cast<int>(views_.size()) - 1;
  }
  std::string& bin() { return bin_; }
  Json views() const { return views_; }

 private:
  std::string bin_;
  Json views_ = Json::array();
};

struct Accessors {
  Json list = Json::array();
  int add(int view, int componentType, size_t count, const char* type, Json min = nullptr,
          Json max = nullptr) {
    Json a{
        {"bufferView", view}, {"componentType", componentType}, {"count", count}, {"type", type}};
    if (!min.is_null()) a["min"] = min;
    if (!max.is_null()) a["max"] = max;
    list.push_back(a);
    return static_cast<int>(list.size()) - 1;
  }
};

// Floats of `n`-component vectors, with their per-component min and max (as glTF wants them:
// the exact float values stored).
template <typename Get>
std::pair<std::vector<float>, std::pair<Json, Json>> packFloats(size_t count, int n, Get get) {
  std::vector<float> out(count * static_cast<size_t>(n));
  std::vector<float> lo(static_cast<size_t>(n), 1e30f), hi(static_cast<size_t>(n), -1e30f);
  for (size_t i = 0; i < count; ++i) {
    for (int c = 0; c < n; ++c) {
      const float v = get(i, c);
      out[i * static_cast<size_t>(n) + static_cast<size_t>(c)] = v;
      lo[static_cast<size_t>(c)] = std::min(lo[static_cast<size_t>(c)], v);
      hi[static_cast<size_t>(c)] = std::max(hi[static_cast<size_t>(c)], v);
    }
  }
  return {out, {Json(lo), Json(hi)}};
}

// A glTF scene of one or more avatars, each with its mesh, skin, node hierarchy, material and
// texture, and its animation channels in one shared animation.
class GltfScene {
 public:
  explicit GltfScene(std::string name) : name_(std::move(name)) {}

  Status add(const Avatar& avatar, const JointAnimation* motion, const Eigen::Vector3d& offset,
             const std::string& name) {
    MC_RETURN_IF_ERROR(checkExportable(avatar));
    const Skeleton& sk = avatar.skeleton;
    const int nj = sk.size();
    if (motion && motion->frames() > 0 && static_cast<int>(motion->rotation.front().size()) != nj) {
      return invalidArgument(str("glTF: the motion has ", motion->rotation.front().size(),
                                 " joints, the avatar ", nj));
    }
    const int base = static_cast<int>(nodes_.size());  // this avatar's joint nodes: base + j
    const int index = static_cast<int>(meshes_.size());
    // Per-vertex UVs: vertices are duplicated along the atlas seams.
    const TriMesh mesh = splitUvSeams(avatar.mesh);
    const size_t nv = mesh.positions.size();
    auto [pos, posRange] = packFloats(
        nv, 3, [&](size_t i, int c) { return static_cast<float>(mesh.positions[i][c]); });
    const int aPos = acc_.add(bin_.add(pos.data(), pos.size() * 4, kArrayBuffer), kFloat, nv,
                              "VEC3", posRange.first, posRange.second);
    std::vector<Eigen::Vector3f> nrm(nv);
    for (size_t i = 0; i < nv; ++i) {
      Eigen::Vector3f n = mesh.normals[i].cast<float>();
      nrm[i] = n.norm() > 0 ? Eigen::Vector3f(n.normalized()) : Eigen::Vector3f(0, 1, 0);
    }
    auto [nor, norRange] = packFloats(nv, 3, [&](size_t i, int c) { return nrm[i][c]; });
    const int aNor =
        acc_.add(bin_.add(nor.data(), nor.size() * 4, kArrayBuffer), kFloat, nv, "VEC3");
    auto [uv, uvRange] =
        packFloats(nv, 2, [&](size_t i, int c) { return static_cast<float>(mesh.uvs[i][c]); });
    const int aUv = acc_.add(bin_.add(uv.data(), uv.size() * 4, kArrayBuffer), kFloat, nv, "VEC2");
    std::vector<uint16_t> joints(nv * 4, 0);
    std::vector<float> weights(nv * 4, 0.f);
    for (size_t i = 0; i < nv; ++i) {
      float sum = 0;
      for (int k = 0; k < 4; ++k) {
        const int j = mesh.skin[i].joint[static_cast<size_t>(k)];
        if (j < 0) continue;
        joints[4 * i + static_cast<size_t>(k)] = static_cast<uint16_t>(j);
        weights[4 * i + static_cast<size_t>(k)] = mesh.skin[i].weight[static_cast<size_t>(k)];
        sum += weights[4 * i + static_cast<size_t>(k)];
      }
      for (int k = 0; k < 4; ++k) weights[4 * i + static_cast<size_t>(k)] /= sum;  // 1 in float
    }
    const int aJoints = acc_.add(bin_.add(joints.data(), joints.size() * 2, kArrayBuffer),
                                 kUnsignedShort, nv, "VEC4");
    const int aWeights =
        acc_.add(bin_.add(weights.data(), weights.size() * 4, kArrayBuffer), kFloat, nv, "VEC4");
    std::vector<uint32_t> idx;
    idx.reserve(mesh.triangles.size() * 3);
    for (const auto& t : mesh.triangles) {
      for (int k = 0; k < 3; ++k) idx.push_back(static_cast<uint32_t>(t[k]));
    }
    const int aIdx = acc_.add(bin_.add(idx.data(), idx.size() * 4, kElementArrayBuffer),
                              kUnsignedInt, idx.size(), "SCALAR");
    // Inverse bind matrices: the rest pose's joint frames are translations to the centres
    // (the placement offset included: the skin binds where the avatar stands).
    std::vector<float> ibm(static_cast<size_t>(nj) * 16, 0.f);
    for (int j = 0; j < nj; ++j) {
      float* m = &ibm[static_cast<size_t>(j) * 16];  // column-major
      m[0] = m[5] = m[10] = m[15] = 1.f;
      const Eigen::Vector3d c = sk.joint(j).center + offset;
      m[12] = static_cast<float>(-c.x());
      m[13] = static_cast<float>(-c.y());
      m[14] = static_cast<float>(-c.z());
    }
    const int aIbm =
        acc_.add(bin_.add(ibm.data(), ibm.size() * 4), kFloat, static_cast<size_t>(nj), "MAT4");
    std::vector<uchar> png;
    if (!cv::imencode(".png", avatar.texture, png))
      return internalError("glTF: the atlas does not encode as PNG");
    const int vImage = bin_.add(png.data(), png.size());

    for (int j = 0; j < nj; ++j) {
      const Joint& jt = sk.joint(j);
      const Eigen::Vector3d t = jt.parent < 0
                                    ? Eigen::Vector3d(jt.center + offset)
                                    : Eigen::Vector3d(jt.center - sk.joint(jt.parent).center);
      Json n{{"name", jt.name}, {"translation", {t.x(), t.y(), t.z()}}};
      Json kids = Json::array();
      for (int c : sk.children(j)) kids.push_back(base + c);
      if (!kids.empty()) n["children"] = kids;
      nodes_.push_back(n);
    }
    const int meshNode = static_cast<int>(nodes_.size());
    nodes_.push_back({{"name", name}, {"mesh", index}, {"skin", index}});
    sceneNodes_.push_back(meshNode);
    sceneNodes_.push_back(base);
    Json skinJoints = Json::array();
    for (int j = 0; j < nj; ++j) skinJoints.push_back(base + j);
    skins_.push_back({{"name", name + " H-Anim"},
                      {"joints", skinJoints},
                      {"skeleton", base},
                      {"inverseBindMatrices", aIbm}});
    Json material{{"name", name + " albedo"},
                  {"pbrMetallicRoughness",
                   {{"baseColorTexture", {{"index", index}}},
                    {"metallicFactor", 0.0},
                    {"roughnessFactor", 1.0}}}};
    if (!avatar.lighting.estimated) {
      // The atlas holds the colours as the cameras saw them, shading included: draw it unlit.
      material["name"] = name + " as seen";
      material["extensions"] = {{"KHR_materials_unlit", Json::object()}};
      unlit_ = true;
    }
    materials_.push_back(material);
    images_.push_back({{"bufferView", vImage}, {"mimeType", "image/png"}});
    textures_.push_back({{"sampler", 0}, {"source", index}});
    meshes_.push_back({{"name", name},
                       {"primitives", Json::array({{{"attributes",
                                                     {{"POSITION", aPos},
                                                      {"NORMAL", aNor},
                                                      {"TEXCOORD_0", aUv},
                                                      {"JOINTS_0", aJoints},
                                                      {"WEIGHTS_0", aWeights}}},
                                                    {"indices", aIdx},
                                                    {"material", index},
                                                    {"mode", 4}}})}});

    if (motion && motion->frames() > 0) {
      const size_t nf = static_cast<size_t>(motion->frames());
      std::vector<float> times(nf);
      for (size_t f = 0; f < nf; ++f)
        times[f] = static_cast<float>(static_cast<double>(f) / motion->fps);
      const int aTime = acc_.add(bin_.add(times.data(), times.size() * 4), kFloat, nf, "SCALAR",
                                 Json::array({times.front()}), Json::array({times.back()}));
      for (int j = 0; j < nj; ++j) {
        std::vector<float> q(nf * 4);
        for (size_t f = 0; f < nf; ++f) {
          const Eigen::Quaterniond& r = motion->rotation[f][static_cast<size_t>(j)];
          Eigen::Vector4f v(static_cast<float>(r.x()), static_cast<float>(r.y()),
                            static_cast<float>(r.z()), static_cast<float>(r.w()));
          v.normalize();
          for (int c = 0; c < 4; ++c) q[4 * f + static_cast<size_t>(c)] = v[c];
        }
        const int aRot = acc_.add(bin_.add(q.data(), q.size() * 4), kFloat, nf, "VEC4");
        samplers_.push_back({{"input", aTime}, {"output", aRot}, {"interpolation", "LINEAR"}});
        channels_.push_back({{"sampler", samplers_.size() - 1},
                             {"target", {{"node", base + j}, {"path", "rotation"}}}});
      }
      std::vector<float> tr(nf * 3);
      for (size_t f = 0; f < nf; ++f) {
        const Eigen::Vector3d p = motion->rootPosition[f] + offset;
        for (int c = 0; c < 3; ++c) tr[3 * f + static_cast<size_t>(c)] = static_cast<float>(p[c]);
      }
      const int aTr = acc_.add(bin_.add(tr.data(), tr.size() * 4), kFloat, nf, "VEC3");
      samplers_.push_back({{"input", aTime}, {"output", aTr}, {"interpolation", "LINEAR"}});
      channels_.push_back({{"sampler", samplers_.size() - 1},
                           {"target", {{"node", base}, {"path", "translation"}}}});
    }
    return Status::ok();
  }

  std::string finish() {
    Json gltf;
    gltf["asset"] = {{"version", "2.0"}, {"generator", "modelcap"}};
    gltf["nodes"] = nodes_;
    gltf["scenes"] = Json::array({{{"name", name_}, {"nodes", sceneNodes_}}});
    gltf["scene"] = 0;
    gltf["skins"] = skins_;
    gltf["materials"] = materials_;
    if (unlit_) gltf["extensionsUsed"] = Json::array({"KHR_materials_unlit"});
    gltf["samplers"] = Json::array(
        {{{"magFilter", 9729}, {"minFilter", 9987}, {"wrapS", 33071}, {"wrapT", 33071}}});
    gltf["images"] = images_;
    gltf["textures"] = textures_;
    gltf["meshes"] = meshes_;
    if (!channels_.empty()) {
      gltf["animations"] =
          Json::array({{{"name", "motion"}, {"samplers", samplers_}, {"channels", channels_}}});
    }
    gltf["accessors"] = acc_.list;
    gltf["bufferViews"] = bin_.views();
    std::string& data = bin_.bin();
    while (data.size() % 4) data.push_back('\0');
    gltf["buffers"] = Json::array({{{"byteLength", data.size()}}});
    std::string json = gltf.dump();
    while (json.size() % 4) json.push_back(' ');
    std::string glb;
    auto u32 = [&](uint32_t v) {
      char b[4];
      std::memcpy(b, &v, 4);
      glb.append(b, 4);
    };
    const uint32_t total =
        12 + 8 + static_cast<uint32_t>(json.size()) + 8 + static_cast<uint32_t>(data.size());
    glb.append("glTF", 4);
    u32(2);
    u32(total);
    u32(static_cast<uint32_t>(json.size()));
    u32(0x4E4F534A);  // JSON
    glb += json;
    u32(static_cast<uint32_t>(data.size()));
    u32(0x004E4942);  // BIN
    glb += data;
    return glb;
  }

 private:
  std::string name_;
  BinBuilder bin_;
  Accessors acc_;
  Json nodes_ = Json::array(), sceneNodes_ = Json::array(), skins_ = Json::array(),
       materials_ = Json::array();
  Json images_ = Json::array(), textures_ = Json::array(), meshes_ = Json::array();
  Json samplers_ = Json::array(), channels_ = Json::array();
  bool unlit_ = false;
};

}  // namespace

Result<std::string> glbBytes(const Avatar& avatar, const JointAnimation* motion,
                             const GltfOptions& o) {
  GltfScene scene(o.name);
  MC_RETURN_IF_ERROR(scene.add(avatar, motion, Eigen::Vector3d::Zero(), o.name));
  return scene.finish();
}

Result<std::string> sceneGlbBytes(const std::vector<SceneAvatar>& avatars, const GltfOptions& o) {
  if (avatars.empty()) return invalidArgument("glTF scene: no avatars");
  GltfScene scene(o.name);
  for (size_t i = 0; i < avatars.size(); ++i) {
    const SceneAvatar& a = avatars[i];
    if (!a.avatar) return invalidArgument("glTF scene: an avatar is missing");
    if (Status s = scene.add(*a.avatar, a.motion, a.offset, str(o.name, "_", i + 1)); !s.isOk()) {
      return invalidArgument(str("avatar ", i + 1, ": ", s.message()));
    }
  }
  return scene.finish();
}

Status writeGlb(const std::string& path, const Avatar& avatar, const JointAnimation* motion,
                const GltfOptions& o) {
  auto bytes = glbBytes(avatar, motion, o);
  if (!bytes.isOk()) return bytes.status();
  return writeFileAtomic(path, *bytes);
}

}  // namespace modelcap
