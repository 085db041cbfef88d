#include "modelcap/studio/capture_folder.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "modelcap/camera/calibration_io.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace fs = std::filesystem;

std::string frameFileName(int frame, const std::string& ext) {
  char name[16];
  std::snprintf(name, sizeof name, "%06d", frame);
  return name + ext;
}

std::string captureImagePath(const std::string& dir, const std::string& view, int frame) {
  return (fs::path(dir) / view / frameFileName(frame, ".png")).string();
}

int CaptureFolder::viewIndex(const std::string& name) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].name == name) return static_cast<int>(i);
  return -1;
}

Status readPngSize(const std::string& path, int* width, int* height) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return notFound(str(path, ": cannot open"));
  unsigned char h[24] = {};
  in.read(reinterpret_cast<char*>(h), sizeof h);
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (in.gcount() != 24 || std::memcmp(h, kSig, 8) != 0 || std::memcmp(h + 12, "IHDR", 4) != 0)
    return dataLoss(str(path, ": not a PNG file (bad signature or header)"));
  auto be32 = [&](int o) {
    return (uint32_t(h[o]) << 24) | (uint32_t(h[o + 1]) << 16) | (uint32_t(h[o + 2]) << 8) |
           h[o + 3];
  };
  *width = static_cast<int>(be32(16));
  *height = static_cast<int>(be32(20));
  return Status::ok();
}

namespace {

// Frame numbers of the "<6 digits>.png" files in a view folder.
Result<std::set<int>> listFrames(const fs::path& viewDir) {
  std::set<int> frames;
  std::error_code ec;
  for (fs::directory_iterator it(viewDir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() != 10 || !endsWith(name, ".png")) continue;
    auto n = parseInt(name.substr(0, 6));
    if (!n || *n < 0) continue;
    frames.insert(static_cast<int>(*n));
  }
  if (ec) return notFound(str(viewDir.string(), ": cannot list: ", ec.message()));
  return frames;
}

Status checkSize(const std::string& path, int w, int h, const Camera& cam) {
  if (w != cam.width || h != cam.height)
    return invalidArgument(str(path, ": image is ", w, "x", h, ", calibration says ", cam.width,
                               "x", cam.height, " for view '", cam.name, "'"));
  return Status::ok();
}

}  // namespace

Result<CaptureFolder> openCaptureFolder(const std::string& dir, const CaptureOpenOptions& options) {
  CaptureFolder folder;
  folder.dir = dir;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return notFound(str(dir, ": capture folder does not exist"));
  const std::string calibPath = (fs::path(dir) / "calibration.yaml").string();
  if (!fs::exists(calibPath, ec))
    return notFound(
        str(calibPath, ": missing calibration (a capture folder needs calibration.yaml)"));
  auto cams = readCalibration(calibPath);
  if (!cams) return cams.status();
  if (cams->empty()) return invalidArgument(str(calibPath, ": no cameras"));
  if (options.views.empty()) {
    folder.cameras = *cams;
  } else {
    for (const auto& v : options.views) {
      auto it =
          std::find_if(cams->begin(), cams->end(), [&](const Camera& c) { return c.name == v; });
      if (it == cams->end()) {
        std::vector<std::string> names;
        for (const auto& c : *cams) names.push_back(c.name);
        return notFound(str(calibPath, ": no view '", v, "' (views: ", join(names, ", "), ")"));
      }
      folder.cameras.push_back(*it);
    }
  }
  std::string firstView;
  for (const auto& cam : folder.cameras) {
    const fs::path viewDir = fs::path(dir) / cam.name;
    if (!fs::is_directory(viewDir, ec))
      return notFound(str(viewDir.string(), ": missing folder for view '", cam.name, "'"));
    auto frames = listFrames(viewDir);
    if (!frames) return frames.status();
    if (frames->empty())
      return notFound(str(viewDir.string(), ": view '", cam.name, "' has no images (expected ",
                          captureImagePath(dir, cam.name, 0), ", ...)"));
    const int n = *frames->rbegin() + 1;
    if (static_cast<int>(frames->size()) != n) {
      for (int i = 0; i < n; ++i)
        if (!frames->count(i))
          return notFound(str(captureImagePath(dir, cam.name, i), ": missing (view '", cam.name,
                              "' has frames up to ", n - 1, ")"));
    }
    if (folder.frames == 0) {
      folder.frames = n;
      firstView = cam.name;
    } else if (n != folder.frames) {
      return invalidArgument(str(viewDir.string(), ": view '", cam.name, "' has ", n,
                                 " frames but view '", firstView, "' has ", folder.frames,
                                 " (mismatched frame counts)"));
    }
  }
  if (options.checkHeaders) {
    for (size_t v = 0; v < folder.cameras.size(); ++v)
      for (int f = 0; f < folder.frames; ++f) {
        const std::string path = folder.imagePath(static_cast<int>(v), f);
        int w = 0, h = 0;
        MC_RETURN_IF_ERROR(readPngSize(path, &w, &h));
        MC_RETURN_IF_ERROR(checkSize(path, w, h, folder.cameras[v]));
      }
  }
  return folder;
}

Result<std::string> readCaptureImageBytes(const CaptureFolder& folder, int view, int frame) {
  if (view < 0 || view >= static_cast<int>(folder.cameras.size()) || frame < 0 ||
      frame >= folder.frames)
    return invalidArgument(str(folder.dir, ": no view ", view, " frame ", frame));
  const std::string path = folder.imagePath(view, frame);
  auto bytes = readFile(path);
  if (!bytes) return bytes.status();
  int w = 0, h = 0;
  MC_RETURN_IF_ERROR(readPngSize(path, &w, &h));
  MC_RETURN_IF_ERROR(checkSize(path, w, h, folder.cameras[static_cast<size_t>(view)]));
  return bytes;
}

Result<cv::Mat> readCaptureImage(const CaptureFolder& folder, int view, int frame) {
  auto bytes = readCaptureImageBytes(folder, view, frame);
  if (!bytes) return bytes.status();
  const std::string path = folder.imagePath(view, frame);
  cv::Mat img;
  try {
    cv::Mat buf(1, static_cast<int>(bytes->size()), CV_8U, bytes->data());
    img = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return dataLoss(str(path, ": unreadable image: ", e.what()));
  }
  if (img.empty()) return dataLoss(str(path, ": unreadable image (cannot decode the PNG)"));
  if (img.depth() != CV_8U) return invalidArgument(str(path, ": expected 8-bit pixels"));
  MC_RETURN_IF_ERROR(
      checkSize(path, img.cols, img.rows, folder.cameras[static_cast<size_t>(view)]));
  if (img.channels() == 1)
    cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  else if (img.channels() == 4)
    cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  return img;
}

Status verifyCaptureFolder(const CaptureFolder& folder) {
  for (int v = 0; v < static_cast<int>(folder.cameras.size()); ++v)
    for (int f = 0; f < folder.frames; ++f) {
      auto img = readCaptureImage(folder, v, f);
      if (!img) return img.status();
    }
  return Status::ok();
}

Result<std::string> encodePng(const cv::Mat& image) {
  std::vector<uchar> buf;
  const std::vector<int> params{cv::IMWRITE_PNG_COMPRESSION, 6, cv::IMWRITE_PNG_STRATEGY,
                                cv::IMWRITE_PNG_STRATEGY_DEFAULT};
  try {
    if (!cv::imencode(".png", image, buf, params)) return internalError("PNG encoding failed");
  } catch (const cv::Exception& e) {
    return internalError(str("PNG encoding failed: ", e.what()));
  }
  return std::string(buf.begin(), buf.end());
}

Status writePng(const std::string& path, const cv::Mat& image) {
  auto bytes = encodePng(image);
  if (!bytes) return Status(bytes.status().code(), str(path, ": ", bytes.status().message()));
  return writeFileAtomic(path, *bytes);
}

Result<CaptureWriter> CaptureWriter::create(const std::string& dir,
                                            const std::vector<Camera>& cameras) {
  MC_RETURN_IF_ERROR(validateCameras(cameras));
  std::error_code ec;
  for (const auto& cam : cameras) {
    fs::create_directories(fs::path(dir) / cam.name, ec);
    if (ec)
      return invalidArgument(
          str((fs::path(dir) / cam.name).string(), ": cannot create: ", ec.message()));
  }
  MC_RETURN_IF_ERROR(writeCalibration((fs::path(dir) / "calibration.yaml").string(), cameras));
  CaptureWriter w;
  w.dir_ = dir;
  w.cameras_ = cameras;
  return w;
}

Status CaptureWriter::write(int view, int frame, const cv::Mat& image) const {
  if (view < 0 || view >= static_cast<int>(cameras_.size()))
    return invalidArgument(str("no view ", view));
  const Camera& cam = cameras_[static_cast<size_t>(view)];
  const std::string path = captureImagePath(dir_, cam.name, frame);
  if (image.cols != cam.width || image.rows != cam.height)
    return invalidArgument(str(path, ": image is ", image.cols, "x", image.rows,
                               ", calibration says ", cam.width, "x", cam.height));
  if (image.type() != CV_8UC3 && image.type() != CV_8UC1)
    return invalidArgument(str(path, ": expected an 8-bit BGR or grey image"));
  return writePng(path, image);
}

}  // namespace modelcap
