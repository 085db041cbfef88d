// modelcap-exporter's logic without sockets: files written when the avatar arrives, the
// tracked motion when the pose stream ends, bad messages and parameters refused, nothing
// half written.
#include <gtest/gtest.h>

#include <filesystem>

#include "../avatar/avatar_test_util.hpp"
#include "../support/param_test_util.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/exporter/exporter_node.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;

const msgs::Avatar& avatarMessage() {
  static const msgs::Avatar m = [] {
    AvatarBuilderOptions o;
    o.texture.size = 256;
    o.refine = false;
    AvatarBuilder b(o);
    Avatar a = b.build(testing::makeScene(4, "orthogonal4", "clean").inputs);
    MC_CHECK(a.built(), a.reason);
    a.seq = 3;
    return toMessage(a);
  }();
  return m;
}

std::string freshDir(const std::string& name) {
  const fs::path d = fs::path(MODELCAP_BIN_DIR).parent_path() / "tests" / "exporter_out" / name;
  fs::remove_all(d);
  return d.string();
}

TEST(ExporterLogic, TheAvatarIsWrittenInEveryFormatWhenItArrives) {
  ExporterNodeOptions o;
  o.outDir = freshDir("arrive");
  o.motion = "walk";
  o.frames = 20;
  auto logic = ExporterLogic::create(o);
  ASSERT_TRUE(logic.isOk()) << logic.status().message();
  const msgs::ExportReport r = (*logic)->onAvatar(avatarMessage());
  EXPECT_EQ(r.reason(), "ok");
  EXPECT_EQ(r.header().seq(), 3u);
  std::set<std::string> names;
  for (const auto& f : r.files()) {
    names.insert(f.path());
    auto bytes = readFile(o.outDir + "/" + f.path());
    ASSERT_TRUE(bytes.isOk()) << f.path();
    EXPECT_EQ(bytes->size(), f.bytes());
    EXPECT_EQ(fnv1a64(*bytes), f.fnv1a64()) << f.path();
  }
  for (const char* n : {"avatar.glb", "avatar.wrl", "avatar_texture.png", "avatar.bvh",
                        "avatar.obj", "avatar.mtl"}) {
    EXPECT_TRUE(names.count(n)) << n;
  }
  // No temporary files are left beside them.
  for (const auto& e : fs::directory_iterator(o.outDir)) {
    EXPECT_TRUE(names.count(e.path().filename().string())) << e.path();
  }
}

TEST(ExporterLogic, TheTrackedMotionIsWrittenWhenTheStreamEnds) {
  ExporterNodeOptions o;
  o.outDir = freshDir("tracked");
  o.formats = {"glb", "bvh"};
  auto logic = ExporterLogic::create(o);
  ASSERT_TRUE(logic.isOk());
  EXPECT_FALSE((*logic)->finish()) << "no avatar, no poses: nothing to write";
  (void)(*logic)->onAvatar(avatarMessage());
  auto a = fromMessage(avatarMessage());
  ASSERT_TRUE(a.isOk());
  const KinematicModel model = avatarModel(*a);
  auto clip = loadMotion(model, "arm-raise", 25, 25.0);
  ASSERT_TRUE(clip.isOk());
  for (size_t f = 0; f < clip->frames.size(); ++f) {
    msgs::Header h;
    h.set_seq(f);
    h.set_stamp_ns(static_cast<int64_t>(f) * 40000000);
    msgs::BodyPose p = poseToMessage(model, clip->frames[f], h);
    if (f == 10) p.set_status(msgs::BodyPose::STATUS_LOST);
    (*logic)->onPose(p);
  }
  auto r = (*logic)->finish();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->reason(), "ok");
  ASSERT_EQ(r->files_size(), 2);
  EXPECT_EQ(r->files(0).path(), "tracked.glb");
  auto bvh = readBvhFile(o.outDir + "/tracked.bvh");
  ASSERT_TRUE(bvh.isOk()) << bvh.status().message();
  EXPECT_EQ(bvh->numFrames(), 25) << "a LOST pose holds the last one";
  EXPECT_NEAR(bvh->frameTime, 0.04, 1e-9) << "the rate from the stamps";
}

TEST(ExporterLogic, BadInputIsSaidAndNothingIsWritten) {
  ExporterNodeOptions o;
  o.outDir = freshDir("bad");
  auto logic = ExporterLogic::create(o);
  ASSERT_TRUE(logic.isOk());
  msgs::Avatar failed;
  failed.set_status(msgs::Avatar::STATUS_FAILED);
  failed.set_reason("no side view");
  auto r = (*logic)->onAvatar(failed);
  EXPECT_NE(r.reason().find("no side view"), std::string::npos);
  EXPECT_EQ(r.files_size(), 0);
  msgs::Avatar broken = avatarMessage();
  broken.mutable_positions()->RemoveLast();
  r = (*logic)->onAvatar(broken);
  EXPECT_NE(r.reason().find("positions"), std::string::npos) << r.reason();
  EXPECT_TRUE(fs::is_empty(o.outDir));
  // A pose of a DOF the avatar does not have.
  (void)(*logic)->onAvatar(avatarMessage());
  msgs::BodyPose p;
  for (int k = 0; k < 9; ++k) p.add_root_rotation(k % 4 == 0 ? 1 : 0);
  for (int k = 0; k < 3; ++k) p.add_root_translation(0);
  auto* ang = p.add_angles();
  ang->set_name("l_tail.wag");
  (*logic)->onPose(p);
  auto f = (*logic)->finish();
  ASSERT_TRUE(f);
  EXPECT_NE(f->reason().find("l_tail.wag"), std::string::npos) << f->reason();
  // A motion that is no motion: the rest pose is written, and the reason says so.
  ExporterNodeOptions m = o;
  m.outDir = freshDir("badmotion");
  m.motion = "moonwalk";
  auto l2 = ExporterLogic::create(m);
  ASSERT_TRUE(l2.isOk());
  r = (*l2)->onAvatar(avatarMessage());
  EXPECT_NE(r.reason().find("moonwalk"), std::string::npos);
  EXPECT_GT(r.files_size(), 0);
}

TEST(ExporterParams, BadValuesAreRefused) {
  EXPECT_TRUE(testing::paramsRefused(declareExporterParams, {}, "out_dir"));
  EXPECT_TRUE(
      testing::paramsRefused(declareExporterParams, {"out_dir=/tmp/x", "formats=glb,fbx"}, "fbx"));
  EXPECT_TRUE(testing::paramsRefused(declareExporterParams, {"out_dir=/tmp/x", "fps=0"}, "fps"));
  ExporterNodeOptions o;
  o.outDir = "/proc/cannot/create";
  auto r = ExporterLogic::create(o);
  ASSERT_FALSE(r.isOk());
  EXPECT_NE(r.status().message().find("/proc/cannot/create"), std::string::npos);
}

}  // namespace
}  // namespace modelcap
