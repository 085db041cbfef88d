// Studio captures for the avatar tests: a subject rendered by a rig (in its capture pose or
// posed otherwise), the front end run on it, the truth beside it.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/avatar/builder.hpp"
#include "modelcap/body/kinematics.hpp"
#include "modelcap/features/front_end.hpp"
#include "modelcap/studio/studio.hpp"

namespace modelcap::testing {

struct AvatarScene {
  StudioSubject subject;
  std::vector<Camera> cameras;
  std::vector<cv::Mat> images, truthMasks;
  std::vector<FrontEndView> front;
  std::vector<AvatarInputView> inputs;       // every view, for AvatarBuilder::build
  TriMesh truthMesh;                         // the subject's surface in the rendered pose
  std::vector<Eigen::Vector3d> truthJoints;  // per skeleton joint, rendered pose
};

// `pose` (optional) moves the subject away from its capture pose before rendering (a DOF
// set kFull model of its skeleton and its zero pose are given).
using PoseEdit = std::function<void(const KinematicModel&, Pose*)>;

inline AvatarScene makeScene(uint64_t seed, const std::string& rig = "orthogonal4",
                             const std::string& realism = "clean",
                             const std::string& model = "body", const PoseEdit& edit = {}) {
  AvatarScene s;
  auto subject = makeStudioSubject(seed, model);
  MC_CHECK(subject.isOk(), subject.status().message());
  s.subject = std::move(*subject);
  auto cams = makeRig(rig, 640, 480);
  MC_CHECK(cams.isOk(), cams.status().message());
  s.cameras = *cams;
  const KinematicModel km(s.subject.skeleton, DofSet::kFull);
  Pose pose = km.zeroPose();
  if (edit) edit(km, &pose);
  const FkResult fk = forwardKinematics(km, pose);
  const std::vector<Eigen::Vector3d> posed = poseVertices(s.subject, fk);
  for (int j = 0; j < s.subject.skeleton.size(); ++j)
    s.truthJoints.push_back(fk.jointPosition(km, j));
  s.truthMesh.positions = posed;
  s.truthMesh.triangles = s.subject.triangles;
  RenderMesh rm;
  toRenderMesh(s.subject, posed, &rm);
  auto realismOptions = RealismOptions::preset(realism, seed);
  MC_CHECK(realismOptions.isOk(), realismOptions.status().message());
  RenderOptions ro;
  ro.realism = *realismOptions;
  Renderer renderer;
  for (const auto& cam : s.cameras) {
    RenderOutput out;
    MC_CHECK(renderer.render(rm, cam, ro, &out).isOk(), "render");
    s.images.push_back(out.colour.clone());
    s.truthMasks.push_back(out.mask.clone());
  }
  std::vector<Segmenter> segs(s.cameras.size());
  s.front = runFrontEnd(s.images, s.cameras, &segs, FeatureDetector());
  s.inputs = toAvatarInputs(s.cameras, s.images, s.front);
  return s;
}

// A scene made once per key and kept for the test binary (subjects take a second to make).
inline const AvatarScene& cachedScene(uint64_t seed, const std::string& rig = "orthogonal4",
                                      const std::string& realism = "clean",
                                      const std::string& model = "body") {
  static std::map<std::string, std::unique_ptr<AvatarScene>> cache;
  auto& p = cache[std::to_string(seed) + "/" + rig + "/" + realism + "/" + model];
  if (!p) p = std::make_unique<AvatarScene>(makeScene(seed, rig, realism, model));
  return *p;
}

// The builder shared by the tests (the generic model and its views are made once).
inline AvatarBuilder& sharedBuilder() {
  static AvatarBuilder builder;
  return builder;
}

}  // namespace modelcap::testing
