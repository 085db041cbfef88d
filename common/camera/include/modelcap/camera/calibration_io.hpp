// Calibration files (DESIGN.md "Calibration"): the modelcap format and the EasyMocap pair.
//
// modelcap calibration.yaml (OpenCV FileStorage YAML):
//   %YAML:1.0
//   ---
//   format: modelcap-calibration
//   version: 1
//   cameras:
//      - { name: front, image_width: 640, image_height: 480,
//          K: !!opencv-matrix 3x3 d, dist: !!opencv-matrix 1xN d (optional, N in 4/5/8),
//          R: !!opencv-matrix 3x3 d, t: !!opencv-matrix 3x1 d }
// x_cam = R * x_world + t, metres, world +Y up. Doubles are written with 17 significant
// digits, so write -> read gives back the same bits.
//
// Every failure is a Status naming the file and the key, e.g.
//   "calib.yaml: cameras[1] ('left'): key 'K': expected a 3x3 matrix, got 3x4".
#pragma once

#include <string>
#include <vector>

#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

// Writes the cameras (validated first; names must be unique) atomically to `path`.
Status writeCalibration(const std::string& path, const std::vector<Camera>& cameras);
// The same text, for messages or tests.
Result<std::string> calibrationToString(const std::vector<Camera>& cameras);
// Reads and validates a modelcap calibration file; the cameras keep the file's order.
Result<std::vector<Camera>> readCalibration(const std::string& path);

// EasyMocap-style pair:
//   intri.yml: names (list of strings), K_<name> (3x3), dist_<name> (1x5, optional),
//              H_<name>/W_<name> (optional image size)
//   extri.yml: Rot_<name> (3x3 rotation) or R_<name> (3x1 Rodrigues vector, or 3x3),
//              T_<name> (3x1, metres)
// Rot_ wins when both rotation keys are present (it is exact; R_ is a derived vector).
struct EasyMocapOptions {
  // Image size used when intri.yml has no H_/W_ keys; 0 = estimate it as twice the
  // principal point (rounded), the usual convention of converters.
  int width = 0;
  int height = 0;
};
Result<std::vector<Camera>> readEasyMocap(const std::string& intriPath,
                                          const std::string& extriPath,
                                          const EasyMocapOptions& options = {});

// Writes the EasyMocap pair (names, K_, dist_, H_, W_ in intri; Rot_, R_ as a Rodrigues
// vector, T_ in extri), for tools that read that layout.
Status writeEasyMocap(const std::string& intriPath, const std::string& extriPath,
                      const std::vector<Camera>& cameras);

// Checks a camera list as the readers do: each camera valid, names unique and usable as
// folder names (non-empty, no '/').
Status validateCameras(const std::vector<Camera>& cameras);

}  // namespace modelcap
