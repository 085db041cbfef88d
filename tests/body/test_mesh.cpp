#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "modelcap/body/generic_model.hpp"
#include "modelcap/body/kinematics.hpp"
#include "modelcap/body/mesh.hpp"

namespace modelcap {
namespace {

TEST(GenericModel, ClosedManifoldInRange) {
  const BodyModel& g = genericModel();
  const MeshTopology topo = analyzeTopology(g.mesh);
  std::printf("generic: %d vertices, %d triangles, %d components, euler %d, boundary %d, nonmanifold %d, flipped %d, degenerate %d\n",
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

}  // namespace
}  // namespace modelcap
