// The studio subject from common/body's parametric subjects (makeSubject): the generic
// model's surface fitted to the seed's skeleton, its painted texture and landmarks.
#include "modelcap/body/subject.hpp"

#include "modelcap/body/mesh.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/studio/studio_subject.hpp"

namespace modelcap {

Result<StudioSubject> makeBodySubject(uint64_t seed) {
  const Subject subject = makeSubject(seed);
  StudioSubject s;
  s.seed = seed;
  s.source = str("body/makeSubject: ", subject.describe());
  s.skeleton = subject.body.skeleton;
  // Per-vertex UVs for the renderer: vertices are duplicated along the atlas seams.
  const TriMesh mesh = splitUvSeams(subject.body.mesh);
  s.positions = mesh.positions;
  s.triangles = mesh.triangles;
  s.uvs = mesh.uvs;
  s.segment = mesh.segment;
  s.skinJoints.resize(mesh.skin.size());
  s.skinWeights.resize(mesh.skin.size());
  for (size_t i = 0; i < mesh.skin.size(); ++i) {
    s.skinJoints[i] = mesh.skin[i].joint;
    s.skinWeights[i] = mesh.skin[i].weight;
  }
  s.texture = subject.texture;
  const Skeleton& sk = s.skeleton;
  auto add = [&](const char* name, const char* joint, const Eigen::Vector3d& p) {
    s.landmarks.push_back({name, *sk.indexOf(joint), p});
  };
  const Landmarks& l = subject.landmarks;
  add("head_top", "skullbase", l.headTop);
  add("l_hand_tip", "l_wrist", l.leftHandTip);
  add("r_hand_tip", "r_wrist", l.rightHandTip);
  add("l_foot", "l_ankle", l.leftToe);
  add("r_foot", "r_ankle", l.rightToe);
  add("l_heel", "l_ankle", l.leftHeel);
  add("r_heel", "r_ankle", l.rightHeel);
  add("l_armpit", "vl5", l.leftArmpit);
  add("r_armpit", "vl5", l.rightArmpit);
  add("crotch", "sacroiliac", l.crotch);
  // Each landmark moves with the skin weights of its nearest vertex.
  for (auto& lm : s.landmarks) {
    size_t best = 0;
    double bestD = 1e300;
    for (size_t i = 0; i < s.positions.size(); ++i) {
      const double d = (s.positions[i] - lm.rest).squaredNorm();
      if (d < bestD) {
        bestD = d;
        best = i;
      }
    }
    lm.skinJoints = s.skinJoints[best];
    lm.skinWeights = s.skinWeights[best];
  }
  MC_RETURN_IF_ERROR(s.validate());
  return s;
}

}  // namespace modelcap
