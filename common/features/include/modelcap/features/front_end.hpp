// The front end of one frame set in one process: each view's image segmented (chroma key,
// border chain) and the body features of the set detected together (front and back views
// first, the side views with limits transferred through the calibrations). What the
// segmenter and feature-detector nodes do over the graph, for the CLI and the evaluations.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "modelcap/camera/camera.hpp"
#include "modelcap/features/features.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap {

struct FrontEndView {
  Segmentation segmentation;
  ViewSilhouette silhouette;  // its camera points into the `cameras` given
  ViewFeatures features;
};

// Segments images[i] (BGR, cameras[i]'s size) with segmenters[i] (one per view, so each keeps
// its own key) and detects the features of the set. Roles come from the calibration
// (viewRoleOf). `cameras` must outlive the result.
std::vector<FrontEndView> runFrontEnd(const std::vector<cv::Mat>& images,
                                      const std::vector<Camera>& cameras,
                                      std::vector<Segmenter>* segmenters,
                                      const FeatureDetector& detector);

// A ViewSilhouette from a segmentation (flags carried over).
ViewSilhouette toViewSilhouette(const Segmentation& seg, const Camera& camera,
                                const cv::Mat& image);

}  // namespace modelcap
