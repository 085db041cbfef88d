#include "modelcap/export/export.hpp"

#include <opencv2/imgcodecs.hpp>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

KinematicModel avatarModel(const Avatar& avatar) {
  return KinematicModel(avatar.skeleton, DofSet::kFull);
}

Result<MotionClip> loadMotion(const KinematicModel& model, const std::string& source, int frames,
                              double fps) {
  if (endsWith(source, ".bvh") || endsWith(source, ".BVH")) {
    auto bvh = readBvhFile(source);
    if (!bvh.isOk()) return bvh.status();
    // A motion that moves too few of our joints is a skeleton we do not know, not a motion.
    size_t mappedJoints = 0;
    for (const auto& [ours, theirs] : mapBvhJoints(*bvh, model.skeleton()))
      mappedJoints += theirs >= 0;
    if (mappedJoints < 8) {
      std::vector<std::string> names;
      for (const auto& j : bvh->joints) {
        if (!j.endSite && names.size() < 8) names.push_back(j.name);
      }
      return invalidArgument(
          str(source, ": its joints (", join(names, ", "), bvh->joints.size() > 8 ? ", ..." : "",
              ") map onto ", mappedJoints, " of the ", model.skeleton().size(),
              " H-Anim joints; name them as the CMU, Mixamo or H-Anim files do"));
    }
    RetargetReport report;
    auto clip = retargetBvh(*bvh, model, RetargetOptions{}, &report);
    if (!clip.isOk()) return invalidArgument(str(source, ": ", clip.status().message()));
    if (frames > 0 && static_cast<int>(clip->frames.size()) > frames)
      clip->frames.resize(static_cast<size_t>(frames));
    if (clip->frames.empty()) return invalidArgument(str(source, ": the file has no frames"));
    return clip;
  }
  ProceduralOptions o;
  o.frames = frames;
  o.fps = fps;
  MC_RETURN_IF_ERROR(o.validate());
  if (source == "arm-raise") return armRaiseMotion(model, o);
  if (source == "walk") return walkMotion(model, o);
  if (source == "run") return runMotion(model, o);
  if (source == "jump") return jumpMotion(model, o);
  return invalidArgument(
      str("motion '", source, "': give arm-raise, walk, run, jump or a .bvh file"));
}

JointAnimation sampleAnimation(const KinematicModel& model, const MotionClip& clip) {
  JointAnimation a;
  a.fps = clip.fps;
  for (const Pose& p : clip.frames) {
    std::vector<Eigen::Quaterniond> q;
    for (const auto& R : model.localRotations(p)) q.push_back(Eigen::Quaterniond(R).normalized());
    // Consecutive keys on the same hemisphere, so interpolation takes the short way.
    if (!a.rotation.empty()) {
      for (size_t j = 0; j < q.size(); ++j) {
        if (q[j].dot(a.rotation.back()[j]) < 0) q[j].coeffs() = -q[j].coeffs();
      }
    }
    a.rotation.push_back(std::move(q));
    a.rootPosition.push_back(model.rootPosition(p));
  }
  return a;
}

Status checkExportable(const Avatar& avatar) {
  if (!avatar.built()) {
    return failedPrecondition(
        str("the avatar is FAILED (", avatar.reason,
            "): there is nothing to export; build it again from a good capture"));
  }
  if (Status s = validateAvatar(avatar); !s.isOk()) {
    return invalidArgument(str("the avatar is broken (", s.message(), "): build it again"));
  }
  return Status::ok();
}

Status writeAvatarBvh(const std::string& path, const KinematicModel& model,
                      const MotionClip& clip) {
  if (clip.frames.empty()) return invalidArgument("BVH: the motion has no frames");
  return writeBvhFile(path, clipToBvh(model, clip));
}

Status writeAvatarObj(const std::string& path, const Avatar& avatar) {
  MC_RETURN_IF_ERROR(checkExportable(avatar));
  if (!endsWith(path, ".obj")) return invalidArgument(str(path, ": an OBJ file name ends in .obj"));
  const std::string stem = path.substr(0, path.size() - 4);
  const auto slash = stem.find_last_of('/');
  const std::string base = slash == std::string::npos ? stem : stem.substr(slash + 1);
  std::vector<uchar> png;
  if (!cv::imencode(".png", avatar.texture, png))
    return internalError("the atlas does not encode as PNG");
  MC_RETURN_IF_ERROR(writeFileAtomic(stem + "_texture.png", std::string(png.begin(), png.end())));
  return writeObj(path, avatar.mesh, base + "_texture.png");
}

}  // namespace modelcap
