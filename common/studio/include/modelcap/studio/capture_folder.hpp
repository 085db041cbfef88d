// Capture folders (DESIGN.md "Capture folder", docs/capture-folder.md):
//   <dir>/calibration.yaml            modelcap calibration (common/camera calibration_io.hpp)
//   <dir>/<view>/<frame:06d>.png      one folder per camera, named as in the calibration,
//                                     frames numbered 000000, 000001, ... without gaps
// Every view holds the same number of frames and every image has its camera's size.
// Failures are a Status whose message names the offending file, e.g.
//   "cap/left/000003.png: image is 320x240, calibration says 640x480".
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

// "<frame:06d><ext>", the file name of a frame in every per-frame folder.
std::string frameFileName(int frame, const std::string& ext);
// "<dir>/<view>/<frame:06d>.png"
std::string captureImagePath(const std::string& dir, const std::string& view, int frame);

struct CaptureFolder {
  std::string dir;
  std::vector<Camera> cameras;  // calibration order
  int frames = 0;               // per view (>= 1)

  std::string imagePath(int view, int frame) const {
    return captureImagePath(dir, cameras.at(static_cast<size_t>(view)).name, frame);
  }
  // Index of the named view, -1 if absent.
  int viewIndex(const std::string& name) const;
};

struct CaptureOpenOptions {
  // Only these views (calibration names), in this order; empty = all of the calibration.
  std::vector<std::string> views;
  // Check every PNG's header (size) at open; decoding errors are found when reading.
  bool checkHeaders = true;
};

// Opens and checks a capture folder: the calibration exists and parses, every selected view
// has a folder with 000000.png.. without gaps, all views have the same frame count, and (with
// checkHeaders) every PNG header is readable and matches its camera's size.
Result<CaptureFolder> openCaptureFolder(const std::string& dir,
                                        const CaptureOpenOptions& options = {});

// Reads one image as CV_8UC3 BGR (grey images are converted); fails naming the file when it
// cannot be decoded or its size differs from the calibration.
Result<cv::Mat> readCaptureImage(const CaptureFolder& folder, int view, int frame);
// The image's file bytes (for publishing PNG without re-encoding), after the same checks.
Result<std::string> readCaptureImageBytes(const CaptureFolder& folder, int view, int frame);

// Decodes every image (slow; for tools and tests).
Status verifyCaptureFolder(const CaptureFolder& folder);

// PNG width/height from the IHDR chunk of the file at `path` (no decoding).
Status readPngSize(const std::string& path, int* width, int* height);

// Writes deterministic PNGs (fixed compression level) into a capture folder.
class CaptureWriter {
 public:
  // Creates <dir> and one folder per camera and writes <dir>/calibration.yaml.
  static Result<CaptureWriter> create(const std::string& dir, const std::vector<Camera>& cameras);
  // Writes <dir>/<view>/<frame>.png; the image must be CV_8UC3 (BGR) or CV_8U of the camera's size.
  Status write(int view, int frame, const cv::Mat& image) const;
  const std::string& dir() const { return dir_; }
  const std::vector<Camera>& cameras() const { return cameras_; }

 private:
  std::string dir_;
  std::vector<Camera> cameras_;
};

// PNG encoding with fixed parameters (same bytes for the same pixels); and writing it atomically.
Result<std::string> encodePng(const cv::Mat& image);
Status writePng(const std::string& path, const cv::Mat& image);

}  // namespace modelcap
