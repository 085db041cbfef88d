// The exporters: every file read by a client nobody here wrote (Khronos glTF-Validator,
// Castle Game Engine's tovrmlx3d, assimp), the animations in the files agreeing with
// common/body's forward kinematics (joint centres within 1 mm), BVH read back to the same
// rotations, and bad input refused with nothing left half written.
//
// Third-party tools: gltf-validator is installed from npm into <build>/npm on first use;
// tovrmlx3d (Debian view3dscene) and assimp (assimp-utils) come with `make test`. A missing
// tool fails the test with the way to install it (tools/install-deps.sh --with-test-tools).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include <opencv2/imgcodecs.hpp>
#include "../avatar/avatar_test_util.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

const fs::path kOut = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "export_out";
const fs::path kNpmDir = fs::path(MODELCAP_BIN_DIR).parent_path() / "npm";

int run(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The avatar of studio subject 4 (built once), a walk of 30 frames on it.
struct Fixture {
  Avatar avatar;
  std::unique_ptr<KinematicModel> model;
  MotionClip clip;
  JointAnimation anim;
};
const Fixture& fixture() {
  static Fixture f = [] {
    Fixture x;
    AvatarBuilderOptions o;
    o.texture.size = 512;
    AvatarBuilder b(o);
    x.avatar = b.build(testing::makeScene(4, "orthogonal4", "studio").inputs);
    MC_CHECK(x.avatar.built(), x.avatar.reason);
    x.model = std::make_unique<KinematicModel>(avatarModel(x.avatar));
    auto clip = loadMotion(*x.model, "walk", 30, 25.0);
    MC_CHECK(clip.isOk(), clip.status().message());
    x.clip = *clip;
    x.anim = sampleAnimation(*x.model, x.clip);
    fs::create_directories(kOut);
    return x;
  }();
  return f;
}

// A minimal GLB reader: the JSON and the BIN chunk, and float accessors.
struct Glb {
  Json json;
  std::string bin;
  std::vector<float> floats(int accessor) const {
    const Json& a = json["accessors"][static_cast<size_t>(accessor)];
    const Json& v = json["bufferViews"][a["bufferView"].get<size_t>()];
    const size_t n = a["count"].get<size_t>();
    const std::string type = a["type"];
    const size_t comps = type == "SCALAR" ? 1
                         : type == "VEC2" ? 2
                         : type == "VEC3" ? 3
                         : type == "VEC4" ? 4
                                          : 16;
    std::vector<float> out(n * comps);
    std::memcpy(out.data(), bin.data() + v["byteOffset"].get<size_t>(), out.size() * 4);
    return out;
  }
};
Glb readGlb(const std::string& bytes) {
  Glb g;
  uint32_t jsonLen = 0, binLen = 0;
  std::memcpy(&jsonLen, bytes.data() + 12, 4);
  g.json = Json::parse(bytes.substr(20, jsonLen));
  std::memcpy(&binLen, bytes.data() + 20 + jsonLen, 4);
  g.bin = bytes.substr(28 + jsonLen, binLen);
  return g;
}

std::vector<Eigen::Vector3d> fkJoints(const KinematicModel& m, const Pose& p) {
  const FkResult fk = forwardKinematics(m, p);
  std::vector<Eigen::Vector3d> out;
  for (int j = 0; j < m.skeleton().size(); ++j) out.push_back(fk.jointPosition(m, j));
  return out;
}

TEST(ExportGltf, TheKhronosValidatorFindsNothing) {
  const Fixture& f = fixture();
  const fs::path file = kOut / "walk.glb";
  ASSERT_TRUE(writeGlb(file.string(), f.avatar, &f.anim).isOk());
  const fs::path rest = kOut / "rest.glb";
  ASSERT_TRUE(writeGlb(rest.string(), f.avatar, nullptr).isOk());
  // gltf-validator from npm, into <build>/npm on first use.
  ASSERT_EQ(run("node --version > /dev/null 2>&1"), 0)
      << "node is not installed (tools/install-deps.sh --with-test-tools)";
  if (!fs::exists(kNpmDir / "node_modules/gltf-validator/package.json")) {
    fs::create_directories(kNpmDir);
    ASSERT_EQ(run("npm install --silent --no-audit --no-fund --prefix '" + kNpmDir.string() +
                  "' gltf-validator > '" + (kNpmDir / "install-gltf.log").string() + "' 2>&1"),
              0)
        << "npm install gltf-validator failed, see " << (kNpmDir / "install-gltf.log");
  }
  fs::copy_file(fs::path(__FILE__).parent_path() / "validate_gltf.mjs",
                kNpmDir / "validate_gltf.mjs", fs::copy_options::overwrite_existing);
  for (const fs::path& p : {file, rest}) {
    const fs::path report = kOut / (p.stem().string() + "_report.json");
    ASSERT_EQ(run("node '" + (kNpmDir / "validate_gltf.mjs").string() + "' '" + p.string() +
                  "' > '" + report.string() + "'"),
              0);
    const Json r = Json::parse(slurp(report));
    EXPECT_EQ(r["errors"], 0) << r.dump(1);
    EXPECT_EQ(r["warnings"], 0) << r.dump(1);
  }
}

TEST(ExportGltf, TheAnimationIsTheForwardKinematics) {
  const Fixture& f = fixture();
  auto bytes = glbBytes(f.avatar, &f.anim);
  ASSERT_TRUE(bytes.isOk()) << bytes.status().message();
  const Glb g = readGlb(*bytes);
  const Skeleton& sk = f.avatar.skeleton;
  const int nj = sk.size();
  ASSERT_EQ(g.json["skins"][0]["joints"].size(), static_cast<size_t>(nj));
  // Node names are the H-Anim joint names; the rest translations the bone offsets.
  for (int j = 0; j < nj; ++j)
    EXPECT_EQ(g.json["nodes"][static_cast<size_t>(j)]["name"], sk.joint(j).name);
  // The channels: rotation of every joint and the root's translation.
  std::vector<std::vector<float>> rot(static_cast<size_t>(nj));
  std::vector<float> rootT;
  const Json& anim = g.json["animations"][0];
  for (const Json& c : anim["channels"]) {
    const int node = c["target"]["node"];
    const int out = anim["samplers"][c["sampler"].get<size_t>()]["output"];
    if (c["target"]["path"] == "rotation") rot[static_cast<size_t>(node)] = g.floats(out);
    if (c["target"]["path"] == "translation") rootT = g.floats(out);
  }
  double worst = 0;
  for (int frame : {0, 7, 19, 29}) {
    // Globals from the file's data: parent * T(translation) * R(rotation).
    std::vector<Eigen::Affine3d> G(static_cast<size_t>(nj));
    for (int j = 0; j < nj; ++j) {
      const Json& n = g.json["nodes"][static_cast<size_t>(j)];
      Eigen::Vector3d t(n["translation"][0], n["translation"][1], n["translation"][2]);
      if (j == 0) t = Eigen::Vector3d(rootT[3 * frame], rootT[3 * frame + 1], rootT[3 * frame + 2]);
      const float* q = &rot[static_cast<size_t>(j)][static_cast<size_t>(4 * frame)];
      const Eigen::Quaterniond r(q[3], q[0], q[1], q[2]);
      Eigen::Affine3d local = Eigen::Translation3d(t) * r;
      G[static_cast<size_t>(j)] =
          sk.joint(j).parent < 0 ? local : G[static_cast<size_t>(sk.joint(j).parent)] * local;
    }
    const auto want = fkJoints(*f.model, f.clip.frames[static_cast<size_t>(frame)]);
    for (int j = 0; j < nj; ++j) {
      worst = std::max(
          worst, (G[static_cast<size_t>(j)].translation() - want[static_cast<size_t>(j)]).norm());
    }
  }
  EXPECT_LT(worst, 0.001) << "metres";
}

TEST(ExportScene, SeveralAvatarsWalkOneBehindAnother) {
  // The paper's Fig. 4: the same avatar three times (a real catwalk takes several people's).
  const Fixture& f = fixture();
  const auto offsets = catwalkOffsets(3);
  std::vector<SceneAvatar> scene;
  for (const auto& o : offsets) scene.push_back({&f.avatar, &f.anim, o});
  const fs::path glb = kOut / "catwalk.glb", wrl = kOut / "catwalk.wrl";
  ASSERT_TRUE(writeScene(glb.string(), scene).isOk());
  ASSERT_TRUE(writeScene(wrl.string(), scene).isOk());
  EXPECT_TRUE(fs::exists(kOut / "catwalk_texture_3.png"));
  // The third avatar's root, at a frame, is the first's moved by its offset.
  const Glb g = readGlb(slurp(glb));
  ASSERT_EQ(g.json["skins"].size(), 3u);
  ASSERT_EQ(g.json["meshes"].size(), 3u);
  const int nj = f.avatar.skeleton.size();
  const Json& anim = g.json["animations"][0];
  std::vector<float> root1, root3;
  for (const Json& c : anim["channels"]) {
    if (c["target"]["path"] != "translation") continue;
    const int node = c["target"]["node"];
    auto v = g.floats(anim["samplers"][c["sampler"].get<size_t>()]["output"]);
    if (node == 0) root1 = v;
    if (node == 2 * (nj + 1)) root3 = v;
  }
  ASSERT_FALSE(root1.empty());
  ASSERT_FALSE(root3.empty());
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(root3[30 + c] - root1[30 + c], offsets[2][c] - offsets[0][c], 1e-5);
  // Both read cleanly in the third-party clients.
  if (fs::exists(kNpmDir / "validate_gltf.mjs")) {
    ASSERT_EQ(run("node '" + (kNpmDir / "validate_gltf.mjs").string() + "' '" + glb.string() +
                  "' > '" + (kOut / "catwalk_report.json").string() + "'"),
              0);
    const Json r = Json::parse(slurp(kOut / "catwalk_report.json"));
    EXPECT_EQ(r["errors"], 0) << r.dump(1);
    EXPECT_EQ(r["warnings"], 0) << r.dump(1);
  }
  ASSERT_EQ(run("cd '" + kOut.string() + "' && tovrmlx3d catwalk.wrl > /dev/null 2> catwalk.err"),
            0);
  EXPECT_EQ(slurp(kOut / "catwalk.err"), "");
  EXPECT_FALSE(writeScene((kOut / "catwalk.fbx").string(), scene).isOk());
  EXPECT_FALSE(writeScene(glb.string(), {}).isOk());
}

TEST(ExportGltf, AssimpImportsTheBonesAndTheAnimation) {
  const Fixture& f = fixture();
  const fs::path file = kOut / "assimp.glb";
  ASSERT_TRUE(writeGlb(file.string(), f.avatar, &f.anim).isOk());
  ASSERT_EQ(run("assimp version > /dev/null 2>&1"), 0)
      << "assimp is not installed (apt-get install assimp-utils)";
  const fs::path info = kOut / "assimp_glb.txt";
  ASSERT_EQ(run("assimp info '" + file.string() + "' > '" + info.string() + "' 2>&1"), 0);
  const std::string text = slurp(info);
  EXPECT_NE(text.find("Bones:              17"), std::string::npos) << text.substr(0, 1500);
  EXPECT_NE(text.find("Animations:         1"), std::string::npos);
  EXPECT_NE(text.find("Animation Channels: 17"), std::string::npos);
  EXPECT_NE(text.find("Textures (embed.):  1"), std::string::npos);
}

// Joint globals of the VRML's Joints at a frame, from the file's text: nested
// T(translation) T(center) R T(-center), the interpolators' key values at that key.
std::vector<Eigen::Vector3d> vrmlJoints(const std::string& text, const Skeleton& sk, int frame) {
  const int nj = sk.size();
  std::vector<Eigen::Affine3d> G(static_cast<size_t>(nj));
  auto values = [&](const std::string& def) {
    const size_t at = text.find("DEF " + def + " ");
    const size_t kv = text.find("keyValue [", at);
    const size_t end = text.find(']', kv);
    std::vector<double> v;
    std::string s = text.substr(kv + 10, end - kv - 10);
    for (char& c : s) {
      if (c == ',') c = ' ';
    }
    std::istringstream in(s);
    double x;
    while (in >> x) v.push_back(x);
    return v;
  };
  const std::vector<double> pos = values("pos_HumanoidRoot");
  std::vector<Eigen::Vector3d> out;
  for (int j = 0; j < nj; ++j) {
    const std::vector<double> r = values("rot_" + sk.joint(j).name);
    const Eigen::Vector3d axis(r[4 * frame], r[4 * frame + 1], r[4 * frame + 2]);
    const Eigen::AngleAxisd R(r[4 * frame + 3], axis.normalized());
    const Eigen::Vector3d c = sk.joint(j).center;
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    if (j == 0) t = Eigen::Vector3d(pos[3 * frame], pos[3 * frame + 1], pos[3 * frame + 2]);
    const Eigen::Affine3d local = Eigen::Translation3d(t + c) * R * Eigen::Translation3d(-c);
    G[static_cast<size_t>(j)] =
        sk.joint(j).parent < 0 ? local : G[static_cast<size_t>(sk.joint(j).parent)] * local;
    out.push_back(G[static_cast<size_t>(j)] * c);
  }
  return out;
}

TEST(ExportVrml, Tovrmlx3dReadsItWithoutAWarning) {
  const Fixture& f = fixture();
  const fs::path file = kOut / "walk.wrl";
  ASSERT_TRUE(writeVrml(file.string(), f.avatar, &f.anim).isOk());
  EXPECT_TRUE(fs::exists(kOut / "walk_texture.png"));
  ASSERT_EQ(run("tovrmlx3d --version > /dev/null 2>&1"), 0)
      << "tovrmlx3d is not installed (apt-get install view3dscene)";
  const fs::path err = kOut / "tovrmlx3d.err";
  ASSERT_EQ(
      run("cd '" + kOut.string() + "' && tovrmlx3d walk.wrl > walk.x3dv 2> '" + err.string() + "'"),
      0);
  const std::string warnings = slurp(err);
  EXPECT_EQ(warnings, "") << warnings.substr(0, 2000);
  EXPECT_GT(fs::file_size(kOut / "walk.x3dv"), 100000u);
  // The checker does see a broken file (a misspelled field).
  std::string text = slurp(file);
  text.replace(text.find("name \"l_elbow\""), 4, "nmae");
  ASSERT_TRUE(writeFileAtomic((kOut / "broken.wrl").string(), text).isOk());
  ASSERT_EQ(run("cd '" + kOut.string() + "' && tovrmlx3d broken.wrl > /dev/null 2> broken.err"), 0);
  EXPECT_NE(slurp(kOut / "broken.err").find("Warning"), std::string::npos);
}

// X_ITE (npm x_ite), a full X3D/VRML browser, in headless Chromium: the rest-pose .wrl seen
// from its front Viewpoint covers what our renderer draws from the same viewpoint (VRML's
// default 45-degree field of view, the smaller side of the window).
TEST(ExportVrml, XiteShowsTheAvatar) {
  const Fixture& f = fixture();
  ASSERT_EQ(run("node --version > /dev/null 2>&1"), 0)
      << "node is not installed (tools/install-deps.sh --with-test-tools)";
  if (!fs::exists(kNpmDir / "node_modules/x_ite/dist/x_ite.min.js") ||
      !fs::exists(kNpmDir / "node_modules/playwright-core/package.json")) {
    fs::create_directories(kNpmDir);
    ASSERT_EQ(
        run("npm install --silent --no-audit --no-fund --prefix '" + kNpmDir.string() +
            "' x_ite playwright-core > '" + (kNpmDir / "install-xite.log").string() + "' 2>&1"),
        0)
        << "npm install x_ite playwright-core failed, see " << (kNpmDir / "install-xite.log");
  }
  const fs::path dir = kNpmDir / "xite";
  fs::create_directories(dir);
  ASSERT_TRUE(writeVrml((dir / "rest.wrl").string(), f.avatar, nullptr).isOk());
  for (const char* file : {"xite_shot.mjs", "xite_page.html"}) {
    fs::copy_file(fs::path(__FILE__).parent_path() / file, dir / file,
                  fs::copy_options::overwrite_existing);
  }
  fs::copy_file(dir / "xite_shot.mjs", kNpmDir / "xite_shot.mjs",
                fs::copy_options::overwrite_existing);
  const fs::path shot = kOut / "xite_rest.png";
  fs::remove(shot);
  ASSERT_EQ(run("timeout 150 node '" + (kNpmDir / "xite_shot.mjs").string() + "' '" +
                kNpmDir.string() + "' 'xite/xite_page.html#rest.wrl' '" + shot.string() + "' > '" +
                (kOut / "xite.log").string() + "' 2>&1"),
            0)
      << slurp(kOut / "xite.log");
  const cv::Mat img = cv::imread(shot.string(), cv::IMREAD_COLOR);
  ASSERT_EQ(img.size(), cv::Size(640, 480));
  const cv::Vec3b bg = img.at<cv::Vec3b>(2, 2);
  cv::Mat shown = cv::Mat::zeros(480, 640, CV_8U);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const cv::Vec3b c = img.at<cv::Vec3b>(y, x);
      if (std::abs(c[0] - bg[0]) + std::abs(c[1] - bg[1]) + std::abs(c[2] - bg[2]) > 30)
        shown.at<uint8_t>(y, x) = 255;
    }
  }
  // The file's front Viewpoint: in front of the body's box centre, 1.6 times its height away.
  const Aabb box = boundingBox(f.avatar.mesh);
  const Eigen::Vector3d mid = 0.5 * (box.min + box.max);
  const double reach = 1.6 * std::max(box.size().y(), 0.5);
  const double focal = 240.0 / std::tan(0.785398 / 2);
  const Camera cam =
      Camera::lookAt("vrml_front", 640, 480, focal, mid + Eigen::Vector3d(0, 0, reach), mid);
  RenderOutput out;
  Renderer r;
  ASSERT_TRUE(r.render(toRenderMesh(f.avatar.mesh), cam, RenderOptions{}, &out).isOk());
  const double inter = cv::countNonZero(shown & out.mask), uni = cv::countNonZero(shown | out.mask);
  EXPECT_GT(inter / uni, 0.9) << "see " << shot;
}

TEST(ExportVrml, TheInterpolatorsAreTheForwardKinematics) {
  const Fixture& f = fixture();
  auto text = vrmlText(f.avatar, &f.anim);
  ASSERT_TRUE(text.isOk()) << text.status().message();
  EXPECT_NE(text->find("PROTO Humanoid"), std::string::npos);
  EXPECT_NE(text->find("DEF hanim_l_forearm Segment"), std::string::npos);
  EXPECT_NE(text->find("DEF hanim_l_hand_tip Site"), std::string::npos);
  EXPECT_NE(text->find("Viewpoint { description \"front\""), std::string::npos);
  double worst = 0;
  for (int frame : {0, 11, 29}) {
    const auto got = vrmlJoints(*text, f.avatar.skeleton, frame);
    const auto want = fkJoints(*f.model, f.clip.frames[static_cast<size_t>(frame)]);
    for (size_t j = 0; j < got.size(); ++j) worst = std::max(worst, (got[j] - want[j]).norm());
  }
  EXPECT_LT(worst, 0.001) << "metres";
}

TEST(ExportBvh, OurReaderReadsBackTheSameRotations) {
  const Fixture& f = fixture();
  const fs::path file = kOut / "walk.bvh";
  ASSERT_TRUE(writeAvatarBvh(file.string(), *f.model, f.clip).isOk());
  auto bvh = readBvhFile(file.string());
  ASSERT_TRUE(bvh.isOk()) << bvh.status().message();
  ASSERT_EQ(bvh->numFrames(), 30);
  double worst = 0;
  for (int frame = 0; frame < 30; ++frame) {
    const auto local = f.model->localRotations(f.clip.frames[static_cast<size_t>(frame)]);
    for (int j = 0; j < f.avatar.skeleton.size(); ++j) {
      const auto bj = bvh->indexOf(f.avatar.skeleton.joint(j).name);
      ASSERT_TRUE(bj) << f.avatar.skeleton.joint(j).name;
      const BvhJoint& jt = bvh->joints[static_cast<size_t>(*bj)];
      std::vector<BvhChannel> rotCh;
      std::vector<double> vals;
      for (size_t c = 0; c < jt.channels.size(); ++c) {
        if (jt.channels[c] >= BvhChannel::kXrotation) {
          rotCh.push_back(jt.channels[c]);
          vals.push_back(bvh->motion(frame, jt.firstChannel + static_cast<int>(c)));
        }
      }
      const Eigen::Matrix3d R = bvhRotation(rotCh, vals.data());
      worst =
          std::max(worst, Eigen::AngleAxisd(R.transpose() * local[static_cast<size_t>(j)]).angle());
    }
  }
  EXPECT_LT(worst, 1e-6) << "radians";
  ASSERT_EQ(run("assimp info '" + file.string() + "' > '" + (kOut / "assimp_bvh.txt").string() +
                "' 2>&1"),
            0);
  EXPECT_NE(slurp(kOut / "assimp_bvh.txt").find("Animations:         1"), std::string::npos);
}

TEST(ExportObj, MeshMaterialAndTextureTogether) {
  const Fixture& f = fixture();
  const fs::path file = kOut / "rest.obj";
  ASSERT_TRUE(writeAvatarObj(file.string(), f.avatar).isOk());
  EXPECT_NE(slurp(kOut / "rest.mtl").find("map_Kd rest_texture.png"), std::string::npos);
  EXPECT_TRUE(fs::exists(kOut / "rest_texture.png"));
  auto back = readObj(file.string());
  ASSERT_TRUE(back.isOk()) << back.status().message();
  EXPECT_EQ(back->numTriangles(), f.avatar.mesh.numTriangles());
  ASSERT_EQ(run("assimp info '" + file.string() + "' > '" + (kOut / "assimp_obj.txt").string() +
                "' 2>&1"),
            0);
  EXPECT_NE(slurp(kOut / "assimp_obj.txt").find("Faces:              20000"), std::string::npos);
}

// The viewer page in headless Chromium (Debian's chromium-headless-shell, software WebGL): at
// a fixed time and the studio's front camera, the avatar three.js draws from the inlined .glb
// covers what common/body's skinning at that frame covers, seen by the same camera.
TEST(ExportHtml, ChromiumShowsThePoseAtTheGivenTime) {
  const Fixture& f = fixture();
  const fs::path page = kOut / "viewer.html";
  auto s = writeHtmlViewer(page.string(), f.avatar, &f.anim);
  ASSERT_TRUE(s.isOk()) << s.message();
  ASSERT_EQ(run("chromium-headless-shell --version > /dev/null 2>&1"), 0)
      << "chromium-headless-shell is not installed (apt-get install chromium-headless-shell)";
  for (int frame : {5, 20}) {
    const double t = frame / f.anim.fps;
    const fs::path shot = kOut / ("viewer_" + std::to_string(frame) + ".png");
    fs::remove(shot);
    const std::string cmd =
        "timeout 120 chromium-headless-shell --no-sandbox --headless --disable-gpu "
        "--disable-background-networking --disable-component-update --disable-sync --no-first-run "
        "--use-angle=swiftshader --enable-unsafe-swiftshader --user-data-dir='" +
        (kOut / "chromium").string() +
        "' --window-size=640,480 --virtual-time-budget=15000 --screenshot='" + shot.string() +
        "' 'file://" + page.string() + "#t=" + std::to_string(t) + "&view=front' > '" +
        (kOut / "chromium.log").string() + "' 2>&1";
    ASSERT_EQ(run(cmd), 0) << slurp(kOut / "chromium.log");
    const cv::Mat img = cv::imread(shot.string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty()) << slurp(kOut / "chromium.log");
    ASSERT_EQ(img.size(), cv::Size(640, 480));
    // What the page shows: everything that is not its background (the controls' strip left out).
    cv::Mat shown = cv::Mat::zeros(480, 640, CV_8U);
    for (int y = 0; y < 440; ++y) {
      for (int x = 0; x < 640; ++x) {
        const cv::Vec3b c = img.at<cv::Vec3b>(y, x);
        if (std::abs(c[0] - 0x3c) + std::abs(c[1] - 0x3c) + std::abs(c[2] - 0x3c) > 30)
          shown.at<uint8_t>(y, x) = 255;
      }
    }
    // Our own render of the same pose: the skinned mesh in the studio's front camera.
    const Camera cam =
        Camera::lookAt("front", 640, 480, 240.0 / 0.3125, {0, 1.15, 4}, {0, 1.15, 0});
    const TriMesh posed = skin(f.avatar.mesh, *f.model, f.clip.frames[static_cast<size_t>(frame)]);
    RenderOutput out;
    Renderer r;
    ASSERT_TRUE(r.render(toRenderMesh(posed), cam, RenderOptions{}, &out).isOk());
    cv::Mat ours = out.mask.clone();
    ours(cv::Rect(0, 440, 640, 40)).setTo(0);
    const double inter = cv::countNonZero(shown & ours), uni = cv::countNonZero(shown | ours);
    EXPECT_GT(inter / uni, 0.9) << "frame " << frame << ": see " << shot;
  }
}

TEST(ExportBadInput, ClearErrorsAndNothingHalfWritten) {
  const Fixture& f = fixture();
  Avatar failed;
  failed.status = AvatarStatus::kFailed;
  failed.reason = "no person in the front view";
  const fs::path p = kOut / "failed.glb";
  Status s = writeGlb(p.string(), failed, nullptr);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("no person in the front view"), std::string::npos);
  EXPECT_FALSE(fs::exists(p));
  // Weights that do not sum to one.
  Avatar broken = f.avatar;
  broken.mesh.skin[10].weight[0] += 0.5f;
  s = writeVrml((kOut / "broken_weights.wrl").string(), broken, nullptr);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("weight"), std::string::npos) << s.message();
  // An index out of range.
  broken = f.avatar;
  broken.mesh.triangles[3][1] = 1 << 20;
  EXPECT_FALSE(glbBytes(broken, nullptr).isOk());
  // An unwritable place: the error names it, nothing is left behind.
  s = writeGlb("/proc/no/such/dir/a.glb", f.avatar, &f.anim);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("/proc/no/such/dir"), std::string::npos) << s.message();
  // A BVH whose joints map onto nothing of ours.
  const fs::path odd = kOut / "odd.bvh";
  ASSERT_TRUE(
      writeFileAtomic(odd.string(),
                      "HIERARCHY\nROOT Blob\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition "
                      "Zposition\n JOINT Tentacle\n {\n  OFFSET 0 1 0\n  CHANNELS 3 Zrotation "
                      "Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\nMOTION\n"
                      "Frames: 1\nFrame Time: 0.04\n0 0 0 0 0 0\n")
          .isOk());
  auto m = loadMotion(*f.model, odd.string());
  ASSERT_FALSE(m.isOk());
  EXPECT_NE(m.status().message().find("odd.bvh"), std::string::npos) << m.status().message();
  EXPECT_FALSE(loadMotion(*f.model, "moonwalk").isOk());
  // A motion of another skeleton.
  JointAnimation wrong = f.anim;
  for (auto& frame : wrong.rotation) frame.pop_back();
  EXPECT_FALSE(glbBytes(f.avatar, &wrong).isOk());
}

}  // namespace
}  // namespace modelcap
