// modelcap-exporter: the avatar and its motion written as files people load
// (common/export; docs/export.md).
//
// Topics (relative to the node's namespace):
//   in:  avatar          modelcap.msgs.Avatar, latched (the avatar-builder's)
//   in:  pose            modelcap.msgs.BodyPose, one per frame set (the tracker's)
//   out: export/written  modelcap.msgs.ExportReport: the files written and their hashes
//
// When: each avatar that arrives is written at once to `out_dir`, in every format of
// `formats` (avatar.glb, avatar.wrl + avatar_texture.png, avatar.obj + .mtl + _texture.png,
// and avatar.bvh), animated by `motion` (walk, run, jump, arm-raise or a .bvh file; empty:
// the rest pose, and no BVH). The poses that arrive are kept, and when the stream ends (the
// node shuts down: the end of a bag replay, Ctrl-C) the tracked motion is written as
// tracked.glb, tracked.wrl and tracked.bvh. A FAILED avatar writes nothing and says why.
// Every file goes through a temporary name; the same messages give the same bytes.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "avatar.pb.h"
#include "modelcap/core/status.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"
#include "pose.pb.h"

namespace modelcap {

struct ExporterNodeOptions {
  std::string outDir;  // required
  std::vector<std::string> formats{"glb", "wrl", "bvh", "obj"};
  std::string motion;  // for the avatar's own files; empty: the rest pose
  int frames = 100;    // of a procedural motion
  double fps = 25.0;
  size_t maxPoses = 100000;  // poses kept for the tracked motion (the oldest are dropped)

  Status validate() const;
};

Result<ExporterNodeOptions> declareExporterParams(ParamSet& params);

class ExporterLogic {
 public:
  static Result<std::unique_ptr<ExporterLogic>> create(const ExporterNodeOptions& options);

  // Writes the avatar's files; the report names them (or says why nothing was written).
  msgs::ExportReport onAvatar(const msgs::Avatar& avatar);
  void onPose(const msgs::BodyPose& pose);
  // The tracked motion's files, when there is an avatar and poses; nullopt otherwise.
  std::optional<msgs::ExportReport> finish();

  size_t poses() const { return poses_.size(); }

 private:
  explicit ExporterLogic(const ExporterNodeOptions& o) : options_(o) {}
  msgs::ExportReport write(const std::string& stem, const MotionClip* clip,
                           const msgs::Header& header);

  ExporterNodeOptions options_;
  std::optional<Avatar> avatar_;
  std::unique_ptr<KinematicModel> model_;
  std::vector<msgs::BodyPose> poses_;
};

int runExporterNode(Node& node, const ExporterNodeOptions& options);

}  // namespace modelcap
