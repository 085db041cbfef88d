// `modelcap track` in one process: every frame of a capture folder segmented and tracked
// from the avatar's capture pose at frame 0 (the avatar's own frame, as the paper's).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "modelcap/segment/segmenter.hpp"
#include "modelcap/track/tracker.hpp"
#include "pose.pb.h"

namespace modelcap {

struct TrackCaptureOptions {
  TrackerOptions tracker;
  SegmenterOptions segmenter;
  std::vector<std::string> views;  // empty: every view with an orthogonal role
  int firstFrame = 0;
  int maxFrames = -1;  // -1: all

  Status validate() const;
};

struct TrackedCapture {
  std::vector<Camera> cameras;  // the views tracked
  std::vector<int> frames;      // folder frame indices
  std::vector<int64_t> stampsNs;
  std::vector<TrackResult> results;
  double seconds = 0;  // tracking alone (not reading or segmenting), wall time
};

// Tracks frames firstFrame.. of the folder: the first one from the avatar's rest pose, each
// later one from the one before. `progress` (optional) gets (done, total).
Result<TrackedCapture> trackCapture(const std::string& dir, const Avatar& avatar,
                                    const TrackCaptureOptions& options,
                                    const std::function<void(int, int)>& progress = {});

// The /pose message of a result (the pose's angles and joints as poseToMessage gives them, the
// status, reason, residual, iterations and the correspondences used per view; `views` names
// the result's views in order).
msgs::BodyPose trackResultToMessage(const KinematicModel& model, const TrackResult& result,
                                    const msgs::Header& header,
                                    const std::vector<std::string>& views);

}  // namespace modelcap
