#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "modelcap/body/generic_model.hpp"
#include "modelcap/body/kinematics.hpp"
#include "modelcap/body/mesh.hpp"
#include "modelcap/body/subject.hpp"

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

namespace modelcap {
namespace {

TEST(GenericModel, ClosedManifoldInRange) {
  const BodyModel& g = genericModel();
  const MeshTopology topo = analyzeTopology(g.mesh);
  std::printf(
      "generic: %d vertices, %d triangles, %d components, euler %d, boundary %d, nonmanifold %d, "
      "flipped %d, degenerate %d\n",
      topo.vertices, topo.triangles, topo.components, topo.eulerCharacteristic, topo.boundaryEdges,
      topo.nonManifoldEdges, topo.inconsistentEdges, topo.degenerateTriangles);
  EXPECT_TRUE(topo.closedManifold());
  EXPECT_EQ(topo.components, 1);
  EXPECT_GE(topo.triangles, 5000);
  EXPECT_LE(topo.triangles, 30000);
  EXPECT_GT(volume(g.mesh), 0.04);
  EXPECT_LT(volume(g.mesh), 0.12);
  const Status st = validateAttributes(g.mesh, g.skeleton);
  EXPECT_TRUE(st.isOk()) << st.toString();
}

std::string outDir() {
  const std::string d = std::string(MODELCAP_BIN_DIR) + "/../body_meshes";
  std::filesystem::create_directories(d);
  return d;
}

void expectValidModel(const BodyModel& m, const std::string& what) {
  const MeshTopology topo = analyzeTopology(m.mesh);
  EXPECT_TRUE(topo.closedManifold()) << what;
  EXPECT_EQ(topo.components, 1) << what;
  EXPECT_EQ(topo.eulerCharacteristic, 2) << what;
  EXPECT_GE(topo.triangles, 5000) << what;
  EXPECT_LE(topo.triangles, 30000) << what;
  const Status st = validateAttributes(m.mesh, m.skeleton);
  EXPECT_TRUE(st.isOk()) << what << ": " << st.toString();
  std::set<int> labels(m.mesh.segment.begin(), m.mesh.segment.end());
  EXPECT_EQ(static_cast<int>(labels.size()), m.skeleton.size() - 1)
      << what << ": every segment has vertices";
  for (int j = 0; j < m.skeleton.size(); ++j)
    EXPECT_TRUE(isInside(m.mesh, m.skeleton.joint(j).center))
        << what << ": joint " << m.skeleton.joint(j).name;
}

TEST(GenericModel, LabelsWeightsJointsInside) {
  expectValidModel(genericModel(), "generic");
}

TEST(GenericModel, JointsInsideByRayParityToo) {
  const BodyModel& g = genericModel();
  for (int j = 0; j < g.skeleton.size(); ++j) {
    // count crossings along +x of the ray (odd = inside); offset to avoid grazing edges
    const Eigen::Vector3d o = g.skeleton.joint(j).center + Eigen::Vector3d(0, 1.3e-5, 0.7e-5);
    const Eigen::Vector3d d(1, 0, 0);
    int hits = 0;
    Eigen::Vector3d p = o;
    double travelled = 0;
    while (auto t = raycast(g.mesh, p, d)) {
      ++hits;
      travelled += *t + 1e-7;
      p = o + travelled * d;
      if (hits > 50) break;
    }
    EXPECT_EQ(hits % 2, 1) << g.skeleton.joint(j).name;
  }
}

TEST(GenericModel, DeterministicBytes) {
  const BodyModel a = buildBodyModel(Skeleton::capture(1.75));
  const BodyModel b = buildBodyModel(Skeleton::capture(1.75));
  ASSERT_EQ(a.mesh.numVertices(), b.mesh.numVertices());
  ASSERT_EQ(a.mesh.numTriangles(), b.mesh.numTriangles());
  EXPECT_EQ(0, std::memcmp(a.mesh.positions.data(), b.mesh.positions.data(),
                           a.mesh.positions.size() * sizeof(Eigen::Vector3d)));
  EXPECT_EQ(0, std::memcmp(a.mesh.triangles.data(), b.mesh.triangles.data(),
                           a.mesh.triangles.size() * sizeof(Eigen::Vector3i)));
  EXPECT_EQ(0, std::memcmp(a.mesh.skin.data(), b.mesh.skin.data(),
                           a.mesh.skin.size() * sizeof(SkinInfluence)));
  EXPECT_EQ(a.mesh.segment, b.mesh.segment);
}

TEST(GenericModel, ZeroPoseSkinIsRest) {
  const BodyModel& g = genericModel();
  const KinematicModel km(g.skeleton, DofSet::kFull);
  const TriMesh posed = skin(g.mesh, km, km.zeroPose());
  double err = 0;
  for (size_t i = 0; i < posed.positions.size(); ++i)
    err = std::max(err, (posed.positions[i] - g.mesh.positions[i]).norm());
  EXPECT_LT(err, 1e-9);
}

TEST(GenericModel, RaisedArmMovesTheHandWithTheWrist) {
  const BodyModel& g = genericModel();
  const KinematicModel km(g.skeleton, DofSet::kFull);
  Pose pose = km.zeroPose();
  ASSERT_TRUE(km.setAnatomical(&pose, "l_shoulder.abduction", 150.0 * M_PI / 180.0));
  const FkResult fk = forwardKinematics(km, pose);
  const TriMesh posed = skin(g.mesh, fk.world_T_segment);
  const int wrist = *g.skeleton.indexOf("l_wrist");
  const SE3& T = fk.world_T_segment[static_cast<size_t>(wrist)];
  EXPECT_GT(fk.jointPosition(km, wrist).y(),
            g.skeleton.joint(*g.skeleton.indexOf("skullbase")).center.y());
  int hand = 0;
  for (size_t i = 0; i < posed.positions.size(); ++i) {
    if (g.mesh.segment[i] != wrist) continue;
    ++hand;
    EXPECT_LT((posed.positions[i] - T * g.mesh.positions[i]).norm(), 0.02);
  }
  EXPECT_GT(hand, 50);
  // the right hand did not move
  const int rw = *g.skeleton.indexOf("r_wrist");
  for (size_t i = 0; i < posed.positions.size(); ++i)
    if (g.mesh.segment[i] == rw) {
      EXPECT_LT((posed.positions[i] - g.mesh.positions[i]).norm(), 1e-9);
    }
  cv::imwrite(outDir() + "/generic_arm_raised_preview.png", previewSheet(posed, cv::Mat(), 500));
  EXPECT_TRUE(analyzeTopology(posed).closedManifold());
}

TEST(Subjects, TwentyRandomSubjectsAreValid) {
  int skirts = 0, coats = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const SubjectParams p = subjectParams(seed);
    Subject s;
    s.params = p;
    s.body = buildBodyModel(subjectSkeleton(p), p.shape, p.clothing);
    EXPECT_GE(s.body.skeleton.height(), 1.50 - 1e-9);
    EXPECT_LE(s.body.skeleton.height(), 1.95 + 1e-9);
    EXPECT_NEAR(s.body.skeleton.height(), p.height_m, 1e-9);
    expectValidModel(s.body, s.describe());
    skirts += p.clothing.lower == LowerGarment::kSkirt;
    coats += p.clothing.longCoat;
    std::printf("%s\n", s.describe().c_str());
  }
  EXPECT_GT(skirts, 0);
  EXPECT_GT(coats, 0);
}

TEST(Subjects, SkirtAndCoatStayClosed) {
  SubjectParams p = subjectParams(77);
  p.clothing.lower = LowerGarment::kSkirt;
  p.clothing.skirtHem = 0.3;
  p.clothing.skirtFlare = 0.14;
  p.clothing.longCoat = true;
  p.clothing.looseSleeves = true;
  const Subject s = makeSubject(p);
  expectValidModel(s.body, "skirt+coat");
  cv::imwrite(outDir() + "/subject_skirt_coat_preview.png",
              previewSheet(s.body.mesh, s.texture, 500));
}

TEST(Subjects, SameSeedSamePersonBitIdentical) {
  const Subject a = makeSubject(5), b = makeSubject(5);
  ASSERT_EQ(a.body.mesh.numVertices(), b.body.mesh.numVertices());
  EXPECT_EQ(0, std::memcmp(a.body.mesh.positions.data(), b.body.mesh.positions.data(),
                           a.body.mesh.positions.size() * sizeof(Eigen::Vector3d)));
  EXPECT_EQ(0, cv::norm(a.texture, b.texture, cv::NORM_INF));
  EXPECT_EQ(a.describe(), b.describe());
  const Subject c = makeSubject(6);
  EXPECT_NE(a.params.height_m, c.params.height_m);
}

TEST(Subjects, LandmarksAreWhereTheyShouldBe) {
  const Subject s = makeSubject(3);
  const Landmarks& L = s.landmarks;
  const Skeleton& k = s.body.skeleton;
  const double H = k.height();
  EXPECT_NEAR(L.headTop.y(), H, 0.02);
  EXPECT_GT(L.leftHandTip.x(), k.joint(*k.indexOf("l_wrist")).center.x());
  EXPECT_LT(L.rightHandTip.x(), k.joint(*k.indexOf("r_wrist")).center.x());
  EXPECT_LT(L.leftToe.y(), 0.02);
  EXPECT_GT(L.leftToe.z(), 0.1 * H / 1.75);
  EXPECT_LT(L.leftHeel.z(), 0.0);
  const double shY = k.joint(*k.indexOf("l_shoulder")).center.y();
  EXPECT_LT(L.leftArmpit.y(), shY);
  EXPECT_GT(L.leftArmpit.y(), shY - 0.2 * H / 1.75);
  EXPECT_GT(L.leftArmpit.x(), 0.1 * H / 1.75);
  EXPECT_LT(L.rightArmpit.x(), -0.1 * H / 1.75);
  const double hipY = k.joint(*k.indexOf("l_hip")).center.y();
  EXPECT_LT(L.crotch.y(), hipY);
  EXPECT_GT(L.crotch.y(), hipY - 0.2 * H / 1.75);
  EXPECT_NEAR(L.crotch.x(), 0.0, 0.01);
}

TEST(Subjects, WriteObjTexturesAndPreviews) {
  const std::string dir = outDir();
  const BodyModel& g = genericModel();
  const cv::Mat gtex = paintTexture(g, ClothingGeometry{}, Appearance{});
  ASSERT_TRUE(writeObj(dir + "/generic.obj", g.mesh, "generic.png").isOk());
  ASSERT_TRUE(writePly(dir + "/generic.ply", g.mesh).isOk());
  cv::imwrite(dir + "/generic.png", gtex);
  cv::imwrite(dir + "/generic_preview.png", previewSheet(g.mesh, gtex, 500));
  cv::imwrite(dir + "/generic_preview_grey.png", previewSheet(g.mesh, cv::Mat(), 500));
  for (uint64_t seed : {1, 2, 3, 4}) {
    const Subject s = makeSubject(seed);
    const std::string base = dir + "/subject" + std::to_string(seed);
    ASSERT_TRUE(
        writeObj(base + ".obj", s.body.mesh, "subject" + std::to_string(seed) + ".png").isOk());
    cv::imwrite(base + ".png", s.texture);
    cv::imwrite(base + "_preview.png", previewSheet(s.body.mesh, s.texture, 500));
    EXPECT_EQ(s.texture.rows, 1024);
    EXPECT_EQ(s.texture.type(), CV_8UC3);
  }
  std::ifstream obj(dir + "/generic.obj");
  std::string line;
  int v = 0, vt = 0, f = 0;
  while (std::getline(obj, line)) {
    if (line.rfind("v ", 0) == 0) ++v;
    if (line.rfind("vt ", 0) == 0) ++vt;
    if (line.rfind("f ", 0) == 0) ++f;
  }
  EXPECT_EQ(v, g.mesh.numVertices());
  EXPECT_EQ(vt, 3 * g.mesh.numTriangles());
  EXPECT_EQ(f, g.mesh.numTriangles());
}

TEST(TriMesh, SplitUvSeamsKeepsGeometry) {
  const BodyModel& g = genericModel();
  const TriMesh s = splitUvSeams(g.mesh);
  EXPECT_GE(s.numVertices(), g.mesh.numVertices());
  EXPECT_EQ(s.numTriangles(), g.mesh.numTriangles());
  for (size_t t = 0; t < s.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT((s.uvs[static_cast<size_t>(s.triangles[t][k])] -
                 g.mesh.cornerUvs[t][static_cast<size_t>(k)])
                    .norm(),
                1e-12);
      EXPECT_EQ(s.positions[static_cast<size_t>(s.triangles[t][k])],
                g.mesh.positions[static_cast<size_t>(g.mesh.triangles[t][k])]);
    }
}

TEST(TriMesh, CubeTopologyAndWinding) {
  TriMesh m;
  for (int i = 0; i < 8; ++i) m.positions.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) m.triangles.emplace_back(t[0], t[1], t[2]);
  const MeshTopology topo = analyzeTopology(m);
  EXPECT_TRUE(topo.closedManifold());
  EXPECT_EQ(topo.eulerCharacteristic, 2);
  EXPECT_NEAR(volume(m), 1.0, 1e-12);
  EXPECT_NEAR(windingNumber(m, Eigen::Vector3d(0.5, 0.5, 0.5)), 1.0, 1e-9);
  EXPECT_NEAR(windingNumber(m, Eigen::Vector3d(1.5, 0.5, 0.5)), 0.0, 1e-9);
  m.triangles.pop_back();
  EXPECT_FALSE(analyzeTopology(m).closedManifold());
  EXPECT_EQ(analyzeTopology(m).boundaryEdges, 3);
}

}  // namespace
}  // namespace modelcap
