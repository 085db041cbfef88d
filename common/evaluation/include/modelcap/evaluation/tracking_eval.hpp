// `modelcap eval tracking`: tracked poses (BodyPose messages, header.seq = the capture
// folder's frame) against the studio's ground truth (groundtruth/joints.jsonl,
// skeleton.json): the mean per-joint position error (MPJPE, mm) per frame, per joint and its
// worst frame, the error of each anatomical angle the poses carry (degrees; the truth's local
// rotations projected onto the same degrees of freedom of the true skeleton), the forearm
// pronation on its own line, the frames LOST, and, given the avatar the tracker used, its
// reprojection: the avatar skinned to each tracked pose and rendered in every calibrated
// view, its mask's IoU against the studio's true mask (groundtruth/<view>/mask).
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "modelcap/avatar/avatar.hpp"
#include "modelcap/core/status.hpp"
#include "pose.pb.h"

namespace modelcap {

struct TrackingEvaluation {
  std::string capture;
  int frames = 0, lost = 0, uncertain = 0;
  double mpjpeMm = 0;  // mean over frames (LOST frames included: their held pose is scored)
  double worstFrameMm = 0;
  int worstFrame = -1;
  std::vector<double> frameMm;                           // per pose, in order
  std::vector<std::pair<std::string, double>> jointMm;   // per joint, mean
  std::vector<std::pair<std::string, double>> angleDeg;  // per DOF the poses carry, mean |error|
  bool hasPronation = false;
  double pronationDeg = 0;  // mean of l/r_elbow.pronation
  // Reprojection IoU per view (mean over the scored frames, and the worst frame), when an
  // avatar was given and the view has true masks.
  struct ViewIou {
    std::string view;
    double meanIou = 0, worstIou = 1;
    int worstFrame = -1, frames = 0;
  };
  std::vector<ViewIou> reprojection;
  std::vector<std::string> notes;
};

// `avatar` (optional): the model the poses drive, for the reprojection IoU. `progress`
// (optional) is called after each scored frame with (done, total).
Result<TrackingEvaluation> evaluateTracking(const std::string& captureDir,
                                            const std::vector<msgs::BodyPose>& poses,
                                            const Avatar* avatar = nullptr,
                                            const std::function<void(int, int)>& progress = {});

std::string formatTrackingEvaluation(const TrackingEvaluation& e);
std::string trackingEvaluationJson(const TrackingEvaluation& e);

}  // namespace modelcap
