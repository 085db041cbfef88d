// Private parts of the renderer shared between its source files.
#pragma once

#include <opencv2/core.hpp>

#include "modelcap/camera/camera.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap::internal {

// Canvas-space information the realism pass needs about the view.
struct ViewGeometry {
  Eigen::Matrix3d K;  // intrinsics of the canvas (principal point shifted by the margin)
  const Camera* camera = nullptr;
};

// Buffers the realism passes reuse between renders (no per-view allocations).
struct RealismScratch {
  cv::Mat uneven, dist, noise;
};

// Background shading of the ideal canvas: uneven backdrop and contact shadow. Writes the
// background colour into every pixel of `colour` where `ids` < 0.
void shadeBackground(const RenderMesh& mesh, const ViewGeometry& view, const RenderOptions& o,
                     const cv::Mat& ids, cv::Mat& colour, RealismScratch& scratch);

// Sensor-side effects on the final colour image: spill, blur, noise.
void applySensorEffects(const Camera& camera, const RenderOptions& o, const cv::Mat& mask,
                        cv::Mat& colour, RealismScratch& scratch);

uint64_t viewSeed(uint64_t seed, const std::string& cameraName);

}  // namespace modelcap::internal
