#include "modelcap/export/export.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "modelcap/bag/reader.hpp"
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
  if (endsWith(source, ".mcap")) {
    auto rec = readPoseRecording(source);
    if (!rec.isOk()) return rec.status();
    if (rec->poses.empty()) return invalidArgument(str(source, ": the recording has no /pose"));
    auto clip = clipFromPoses(rec->poses, model, fps);
    if (!clip.isOk()) return invalidArgument(str(source, ": ", clip.status().message()));
    if (frames > 0 && static_cast<int>(clip->frames.size()) > frames)
      clip->frames.resize(static_cast<size_t>(frames));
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
  return invalidArgument(str("motion '", source,
                             "': give arm-raise, walk, run, jump, a .bvh file or a .mcap "
                             "recording of /pose"));
}

Result<PoseRecording> readPoseRecording(const std::string& path) {
  auto reader = bag::McapReader::open(path);
  if (!reader.isOk()) return reader.status();
  PoseRecording rec;
  bag::ReadFilter filter;
  filter.topics = {"/pose", "/avatar"};
  Status bad;
  Status s = (*reader)->forEach(filter, [&](const bag::MessageView& m) {
    const bool isPose = m.channel && m.channel->topic == "/pose";
    const char* want = isPose ? "modelcap.msgs.BodyPose" : "modelcap.msgs.Avatar";
    if (!m.schema || m.schema->name != want) {
      bad = invalidArgument(str(path, ": ", isPose ? "/pose" : "/avatar", " carries ",
                                m.schema ? m.schema->name : "no schema", ", not ", want));
      return false;
    }
    if (isPose) {
      msgs::BodyPose p;
      if (!p.ParseFromString(m.message.data)) {
        bad = dataLoss(
            str(path, ": the /pose message at log time ", m.message.logTime, " does not parse"));
        return false;
      }
      rec.poses.push_back(std::move(p));
      return true;
    }
    msgs::Avatar am;
    if (!am.ParseFromString(m.message.data)) {
      bad = dataLoss(str(path, ": the /avatar message does not parse"));
      return false;
    }
    auto a = fromMessage(am);
    if (!a.isOk()) {  // the poses are still good: said, not fatal
      rec.avatar.reset();
      rec.avatarProblem = str(path, ": /avatar: ", a.status().message());
      return true;
    }
    rec.avatar = std::move(*a);
    rec.avatarProblem.clear();
    return true;
  });
  MC_RETURN_IF_ERROR(s);
  MC_RETURN_IF_ERROR(bad);
  return rec;
}

Result<Pose> poseFromMessage(const msgs::BodyPose& m, const KinematicModel& model) {
  if (m.root_rotation_size() != 9 || m.root_translation_size() != 3) {
    return invalidArgument(str("pose #", m.header().seq(),
                               ": root_rotation needs 9 values and root_translation 3 (got ",
                               m.root_rotation_size(), " and ", m.root_translation_size(), ")"));
  }
  Eigen::Matrix3d R;
  for (int k = 0; k < 9; ++k) R(k / 3, k % 3) = m.root_rotation(k);
  const Eigen::Vector3d t(m.root_translation(0), m.root_translation(1), m.root_translation(2));
  if (!R.allFinite() || !t.allFinite() ||
      (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 ||
      std::abs(R.determinant() - 1) > 1e-4) {
    return invalidArgument(
        str("pose #", m.header().seq(), ": the root rotation is not a rotation"));
  }
  Pose pose = model.zeroPose();
  const Eigen::Quaterniond q(R);
  pose.root = SE3(q.normalized().toRotationMatrix(), t);
  for (const auto& a : m.angles()) {
    if (!std::isfinite(a.radians()))
      return invalidArgument(str("pose #", m.header().seq(), ": ", a.name(), " is not finite"));
    if (!model.setAnatomical(&pose, a.name(), a.radians())) {
      return invalidArgument(str("pose #", m.header().seq(),
                                 ": the avatar's model has no degree of freedom '", a.name(), "'"));
    }
  }
  return pose;
}

msgs::BodyPose poseToMessage(const KinematicModel& model, const Pose& pose,
                             const msgs::Header& header) {
  msgs::BodyPose m;
  *m.mutable_header() = header;
  m.set_dof_set(model.dofSet() == DofSet::kPaper21 ? "paper21" : "full");
  const Eigen::Matrix3d& R = pose.root.R;
  for (int k = 0; k < 9; ++k) m.add_root_rotation(R(k / 3, k % 3));
  for (int k = 0; k < 3; ++k) m.add_root_translation(pose.root.t[k]);
  for (const Dof& d : model.dofs()) {
    auto* a = m.add_angles();
    a->set_name(d.name);
    a->set_radians(*model.anatomical(pose, d.name));
  }
  const FkResult fk = forwardKinematics(model, pose);
  for (int j = 0; j < model.skeleton().size(); ++j) {
    auto* jp = m.add_joints();
    const Eigen::Vector3d p = fk.jointPosition(model, j);
    jp->set_name(model.skeleton().joint(j).name);
    jp->set_x(p.x());
    jp->set_y(p.y());
    jp->set_z(p.z());
  }
  m.set_status(msgs::BodyPose::STATUS_TRACKING);
  m.set_reason("ok");
  return m;
}

Result<MotionClip> clipFromPoses(const std::vector<msgs::BodyPose>& poses,
                                 const KinematicModel& model, double defaultFps) {
  MotionClip clip;
  clip.fps = defaultFps;
  std::vector<int64_t> dt;
  for (size_t i = 1; i < poses.size(); ++i) {
    const int64_t d = poses[i].header().stamp_ns() - poses[i - 1].header().stamp_ns();
    if (d > 0) dt.push_back(d);
  }
  if (!dt.empty()) {
    std::sort(dt.begin(), dt.end());
    clip.fps = 1e9 / static_cast<double>(dt[dt.size() / 2]);
  }
  for (const auto& m : poses) {
    if (m.status() == msgs::BodyPose::STATUS_LOST) {
      if (!clip.frames.empty()) clip.frames.push_back(clip.frames.back());
      continue;
    }
    auto p = poseFromMessage(m, model);
    if (!p.isOk()) return p.status();
    clip.frames.push_back(*p);
  }
  if (clip.frames.empty())
    return invalidArgument("no tracked pose in the stream (every one LOST, or none)");
  return clip;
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

std::vector<Eigen::Vector3d> catwalkOffsets(int n) {
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < n; ++i) out.emplace_back(i % 2 ? 0.35 : -0.35, 0.0, -1.6 * i);
  return out;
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
