// modelcap-tracker: the latched avatar and every frame set's silhouettes in, the person's
// pose out, one per frame set (paper section 3; the method is in
// common/track/include/modelcap/track/tracker.hpp).
//
// Topics (relative to the node's namespace), for each view V of the `views` parameter:
//   in:  avatar                 modelcap.msgs.Avatar, latched (the avatar-builder's)
//   in:  camera/V/calibration   modelcap.msgs.CameraCalibration, latched
//   in:  silhouette/V           modelcap.msgs.Silhouette
//   out: pose                   modelcap.msgs.BodyPose, one per complete frame set
//
// Frame sets: the silhouettes of one moment (header seq and stamp), gathered by the shared
// FrameSetSync; a set still missing a view when `pending_sets` newer ones have started is
// dropped with a warning. Complete sets that arrive before the avatar (the avatar-builder
// builds it from the first one) are held, the last `pending_sets` of them, and tracked when
// it arrives; the first tracked set starts from the avatar's capture pose, as the paper's. A new
// avatar (a rebuild) starts the tracking again from its capture pose. A view without a person, or
// a set the fit breaks down on, gives a LOST pose with its reason (the last good pose held),
// and the next set starts from the last good pose (recovery).
// The logic (TrackerLogic) needs no sockets; runTrackerNode() wires it to a Node. Output is a
// function of the input messages alone, so a replay is byte-identical.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "avatar.pb.h"
#include "image.pb.h"
#include "modelcap/graph/frame_sync.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"
#include "modelcap/track/tracker.hpp"
#include "pose.pb.h"
#include "silhouette.pb.h"

namespace modelcap {

struct TrackerNodeOptions {
  std::vector<std::string> views{"front", "left", "back", "right"};
  TrackerOptions tracker;
  int pendingSets = 4;

  Status validate() const;
};

Result<TrackerNodeOptions> declareTrackerParams(ParamSet& params);

class TrackerLogic {
 public:
  static Result<std::unique_ptr<TrackerLogic>> create(const TrackerNodeOptions& options);

  struct Output {
    std::optional<msgs::BodyPose> pose;
    std::vector<std::string> warnings;
  };
  void onCalibration(const std::string& view, const msgs::CameraCalibration& c,
                     std::vector<std::string>* warnings);
  // The held frame sets' poses, once a good avatar arrives; else a warning.
  std::vector<Output> onAvatar(const msgs::Avatar& avatar);
  std::vector<Output> onSilhouette(const std::string& view, const msgs::Silhouette& s);
  size_t tracked() const { return tracked_; }

 private:
  explicit TrackerLogic(const TrackerNodeOptions& o);
  Output trackSet(const FrameSetSync<msgs::Silhouette>::Set& set);

  TrackerNodeOptions options_;
  FrameSetSync<msgs::Silhouette> sync_;
  std::vector<std::optional<Camera>> cameras_;
  std::unique_ptr<Tracker> tracker_;
  std::optional<Avatar> avatar_;
  std::vector<FrameSetSync<msgs::Silhouette>::Set> held_;  // complete sets before the avatar
  bool saidNoAvatar_ = false;
  size_t tracked_ = 0;
};

int runTrackerNode(Node& node, const TrackerNodeOptions& options);

}  // namespace modelcap
