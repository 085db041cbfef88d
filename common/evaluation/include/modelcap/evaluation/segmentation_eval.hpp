// `modelcap eval segmentation`: runs the segmenter and the feature detector on capture
// folders and measures them against the studio's ground truth (docs/capture-folder.md):
// mask IoU, boundary error, the error of each landmark, part-label accuracy.
//
// Ground-truth parts: the studio labels its 16 H-Anim segments; they map onto the seven
// parts as head = skull + c4 (neck), arms = upper arm + forearm + hand, legs = thigh + calf +
// hindfoot, and the trunk (c7, pelvis) is split at the row of the true armpits into
// shoulders (above) and torso (below).
#pragma once

#include <array>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "modelcap/core/status.hpp"
#include "modelcap/evaluation/metrics.hpp"
#include "modelcap/features/features.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap {

struct SegmentationEvalOptions {
  SegmenterOptions segmenter;
  FeatureOptions features;
  std::vector<std::string> views;  // empty: all of the calibration
  int firstFrame = 0;
  int maxFrames = -1;         // -1: all
  // Non-empty: <dir>/<capture>_<view>_<frame>.png overlays and ..._parts.png, the 8-bit
  // part-label images (BodyPart values).
  std::string overlayDir;
};

// One view of one frame.
struct ViewEvaluation {
  std::string capture;  // folder name
  std::string view;
  ViewRole role = ViewRole::kFront;
  int frame = 0;
  std::string realism;  // from groundtruth/info.json ("" when unknown)
  bool hasTruth = false;      // a true mask: IoU and boundary are scored
  bool hasParts = false;      // and true part labels (with groundtruth/labels.json)
  bool hasLandmarks = false;  // true landmarks (groundtruth/<view>/landmarks/<frame>.json)
  SegmentStatus segmentStatus = SegmentStatus::kBadInput;
  FeatureStatus featureStatus = FeatureStatus::kBadInput;
  std::string reason;  // the feature detector's (or segmenter's) reason
  double iou = 0;
  BoundaryError boundary;
  // Per landmark: evaluated when the view reports it and the truth sees it (visible and in
  // the image); error in pixels; estimated = the detector did not see it (low confidence).
  std::array<bool, kLandmarkCount> evaluated{};
  std::array<bool, kLandmarkCount> estimated{};
  std::array<double, kLandmarkCount> errorPx{};
  double partAccuracy = 0;  // on the pixels set in both masks
  int partPixels = 0;
  std::array<int, kBodyPartCount> partTruth{}, partHit{};  // per-part recall counts
};

// The seven-part truth of a studio label image (see the top of this file).
// `segmentOfId[id]` names the studio segment of label id; armpitRow = mean row of the true
// armpits in this view.
cv::Mat truthParts(const cv::Mat& studioLabels, const std::vector<std::string>& segmentOfId,
                   double armpitRow);

// Evaluates every frame (or the selected ones) of a capture folder. Fails when the folder
// cannot be opened; a folder without ground truth is evaluated for detection only (hasTruth
// false). `progress` (optional) gets (done, total) view counts.
Result<std::vector<ViewEvaluation>> evaluateCapture(
    const std::string& dir, const SegmentationEvalOptions& options,
    const std::function<void(int, int)>& progress = {});

// The tables `modelcap eval segmentation` prints: segmentation per view, landmark errors
// (mean / max / count per view role), part accuracy, feature status counts, and the issue's
// targets with pass/FAIL.
std::string formatEvaluation(const std::vector<ViewEvaluation>& results);
// One JSON object per view evaluation, one per line.
std::string evaluationJsonLines(const std::vector<ViewEvaluation>& results);

// True when every target is met (for scripts: `eval segmentation --check`).
bool evaluationMeetsTargets(const std::vector<ViewEvaluation>& results);

}  // namespace modelcap
