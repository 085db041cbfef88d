// Writing a studio capture to disk: the capture folder plus its ground truth
// (layout in docs/capture-folder.md), and the contact sheet that shows it.
#pragma once

#include <functional>
#include <opencv2/core.hpp>
#include <string>

#include "modelcap/core/status.hpp"
#include "modelcap/studio/studio.hpp"

namespace modelcap {

// Renders every frame of `studio` and writes <dir>/calibration.yaml, <dir>/<view>/<frame>.png
// and <dir>/groundtruth/... . Deterministic: the same options give the same bytes.
// `progress` (optional) is called after each frame with (frames done, total).
Status writeStudioCapture(Studio& studio, const std::string& dir,
                          const std::function<void(int, int)>& progress = {});

// "<dir>/groundtruth/<view>/<layer>/<frame:06d>.<png|json>" for layer "mask", "labels"
// (PNG) or "landmarks" (JSON): where writeStudioCapture puts a view's per-frame truth.
std::string groundTruthPath(const std::string& dir, const std::string& view,
                            const std::string& layer, int frame);

// JSON texts of the ground truth (also used by the camera node's tests).
std::string skeletonJson(const Skeleton& skeleton);
std::string labelsJson(const Skeleton& skeleton);
std::string frameJointsJsonLine(const Studio& studio, const StudioFrame& frame);
std::string viewLandmarksJson(const Studio& studio, const StudioFrame& frame, int view);

struct SheetOptions {
  int frame = 0;
  int tileWidth = 320;  // each view is scaled to this width
  int columns = 2;
  bool drawMaskOutline = true;
  // What the tiles show: "colour" (the camera images), "mask" or "labels" (the ground-truth
  // images; labels in a fixed palette, one colour per part id).
  std::string layer = "colour";
};
// The fixed label palette of contact sheets (BGR; id 0 = black).
cv::Vec3b labelColour(int id);
// A contact sheet of the views of one frame of a capture folder, with the ground truth
// (<dir>/groundtruth) drawn on: mask outline (yellow), skeleton (bones in green, joints red),
// landmarks (magenta, named). Views without ground truth are shown plain.
Result<cv::Mat> makeContactSheet(const std::string& dir, const SheetOptions& options = {});

}  // namespace modelcap
