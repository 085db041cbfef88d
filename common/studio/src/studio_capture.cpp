#include "modelcap/studio/studio_capture.hpp"

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/studio/capture_folder.hpp"

namespace modelcap {
namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

Json vec(const Eigen::Vector3d& v) {
  return Json::array({v.x(), v.y(), v.z()});
}
Json mat(const Eigen::Matrix3d& m) {
  Json a = Json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a.push_back(m(r, c));
  return a;
}
Json viewPoint(const std::string& name, const Eigen::Vector3d& world, const ViewPoint& p,
               bool surface) {
  Json j;
  j["name"] = name;
  j["position"] = vec(world);
  j["pixel"] = Json::array({p.pixel.x(), p.pixel.y()});
  j["depth"] = p.depth;
  j["in_image"] = p.inImage;
  j["on_mask"] = p.onMask;
  if (surface) j["visible"] = p.visible;
  return j;
}

}  // namespace

std::string skeletonJson(const Skeleton& sk) {
  Json j;
  j["format"] = "modelcap-skeleton";
  j["units"] = "metres, world +Y up, facing +Z, rest pose (capture)";
  Json joints = Json::array();
  for (int i = 0; i < sk.size(); ++i) {
    const Joint& jt = sk.joint(i);
    Json e;
    e["name"] = jt.name;
    e["segment"] = jt.segment;
    e["parent"] = jt.parent >= 0 ? Json(sk.joint(jt.parent).name) : Json(nullptr);
    e["parent_index"] = jt.parent;
    e["center"] = vec(jt.center);
    joints.push_back(e);
  }
  j["joints"] = joints;
  Json sites = Json::array();
  for (const auto& s : sk.sites())
    sites.push_back(
        Json{{"name", s.name}, {"joint", sk.joint(s.joint).name}, {"position", vec(s.position)}});
  j["sites"] = sites;
  return j.dump(1) + "\n";
}

std::string labelsJson(const Skeleton& sk) {
  Json j;
  j["format"] = "modelcap-part-labels";
  j["note"] = "label image value -> H-Anim segment; id = skeleton joint index, 0 = background";
  Json rows = Json::array();
  for (const auto& l : partLabelTable(sk))
    rows.push_back(Json{{"id", l.id}, {"segment", l.segment}, {"joint", l.joint}});
  j["labels"] = rows;
  return j.dump(1) + "\n";
}

std::string frameJointsJsonLine(const Studio& studio, const StudioFrame& f) {
  const Skeleton& sk = studio.model().skeleton();
  Json j;
  j["frame"] = f.index;
  j["stamp_ns"] = f.stampNs;
  Json joints;
  for (int i = 0; i < sk.size(); ++i) {
    const size_t k = static_cast<size_t>(i);
    joints[sk.joint(i).name] = Json{{"position", vec(f.jointPositions[k])},
                                    {"rotation", mat(f.localRotations[k])},
                                    {"segment_rotation", mat(f.segmentRotations[k])}};
  }
  j["joints"] = joints;
  Json lm;
  for (size_t i = 0; i < f.landmarks.size(); ++i)
    lm[studio.subject().landmarks[i].name] = vec(f.landmarks[i]);
  j["landmarks"] = lm;
  return j.dump() + "\n";
}

std::string viewLandmarksJson(const Studio& studio, const StudioFrame& f, int view) {
  const Skeleton& sk = studio.model().skeleton();
  const StudioView& v = f.views.at(static_cast<size_t>(view));
  Json j;
  j["view"] = studio.cameras()[static_cast<size_t>(view)].name;
  j["frame"] = f.index;
  j["stamp_ns"] = f.stampNs;
  Json lms = Json::array();
  for (size_t i = 0; i < v.landmarks.size(); ++i)
    lms.push_back(
        viewPoint(studio.subject().landmarks[i].name, f.landmarks[i], v.landmarks[i], true));
  j["landmarks"] = lms;
  Json joints = Json::array();
  for (size_t i = 0; i < v.joints.size(); ++i)
    joints.push_back(
        viewPoint(sk.joint(static_cast<int>(i)).name, f.jointPositions[i], v.joints[i], false));
  j["joints"] = joints;
  return j.dump(1) + "\n";
}

std::string groundTruthPath(const std::string& dir, const std::string& view,
                            const std::string& layer, int frame) {
  return (fs::path(dir) / "groundtruth" / view / layer /
          frameFileName(frame, layer == "landmarks" ? ".json" : ".png"))
      .string();
}

Status writeStudioCapture(Studio& studio, const std::string& dir,
                          const std::function<void(int, int)>& progress) {
  auto writer = CaptureWriter::create(dir, studio.cameras());
  if (!writer) return writer.status();
  const fs::path gt = fs::path(dir) / "groundtruth";
  std::error_code ec;
  for (const auto& cam : studio.cameras())
    for (const char* sub : {"mask", "labels", "landmarks"}) {
      fs::create_directories(gt / cam.name / sub, ec);
      if (ec)
        return invalidArgument(
            str((gt / cam.name / sub).string(), ": cannot create: ", ec.message()));
    }
  const StudioOptions& o = studio.options();
  Json info;
  info["format"] = "modelcap-studio-groundtruth";
  info["version"] = 1;
  info["subject_seed"] = o.subjectSeed;
  info["subject_source"] = studio.subject().source;
  info["rig"] = o.rig;
  info["width"] = o.width;
  info["height"] = o.height;
  info["motion"] = o.motion.empty() ? "still" : o.motion;
  info["frames"] = studio.frames();
  info["fps"] = studio.fps();
  info["realism"] = o.realism;
  Json views = Json::array();
  for (const auto& c : studio.cameras()) views.push_back(c.name);
  info["views"] = views;
  Json lmNames = Json::array();
  for (const auto& l : studio.subject().landmarks) lmNames.push_back(l.name);
  info["landmarks"] = lmNames;
  MC_RETURN_IF_ERROR(writeFileAtomic((gt / "info.json").string(), info.dump(1) + "\n"));
  const Skeleton& sk = studio.model().skeleton();
  MC_RETURN_IF_ERROR(writeFileAtomic((gt / "skeleton.json").string(), skeletonJson(sk)));
  MC_RETURN_IF_ERROR(writeFileAtomic((gt / "labels.json").string(), labelsJson(sk)));
  MC_RETURN_IF_ERROR(writeSubjectObj((gt / "subject.obj").string(), "subject.mtl",
                                     "subject_texture.png", studio.subject()));
  MC_RETURN_IF_ERROR(writePng((gt / "subject_texture.png").string(), studio.subject().texture));

  std::string jointsLines;
  StudioFrame f;
  for (int i = 0; i < studio.frames(); ++i) {
    MC_RETURN_IF_ERROR(studio.frame(i, &f, true));
    jointsLines += frameJointsJsonLine(studio, f);
    for (size_t v = 0; v < studio.cameras().size(); ++v) {
      const std::string& name = studio.cameras()[v].name;
      const StudioView& view = f.views[v];
      MC_RETURN_IF_ERROR(writer->write(static_cast<int>(v), i, view.render.colour));
      MC_RETURN_IF_ERROR(writePng(groundTruthPath(dir, name, "mask", i), view.render.mask));
      MC_RETURN_IF_ERROR(writePng(groundTruthPath(dir, name, "labels", i), view.render.labels));
      MC_RETURN_IF_ERROR(writeFileAtomic(groundTruthPath(dir, name, "landmarks", i),
                                         viewLandmarksJson(studio, f, static_cast<int>(v))));
    }
    if (progress) progress(i + 1, studio.frames());
  }
  return writeFileAtomic((gt / "joints.jsonl").string(), jointsLines);
}

cv::Vec3b labelColour(int id) {
  if (id <= 0) return {0, 0, 0};
  static const cv::Vec3b kPalette[] = {
      {75, 25, 230},  {75, 180, 60},   {25, 225, 255}, {200, 130, 0},
      {48, 130, 245}, {180, 30, 145},  {240, 240, 70}, {230, 50, 240},
      {60, 245, 210}, {212, 190, 250}, {128, 128, 0},  {255, 190, 220},
      {40, 110, 170}, {200, 250, 255}, {0, 0, 128},    {195, 255, 170}};
  return kPalette[(id - 1) % 16];
}

Result<cv::Mat> makeContactSheet(const std::string& dir, const SheetOptions& options) {
  CaptureOpenOptions oo;
  auto folder = openCaptureFolder(dir, oo);
  if (!folder) return folder.status();
  if (options.frame < 0 || options.frame >= folder->frames)
    return invalidArgument(
        str(dir, ": no frame ", options.frame, " (", folder->frames, " frames)"));
  const fs::path gt = fs::path(dir) / "groundtruth";
  std::vector<int> parents;
  if (auto sk = readFile((gt / "skeleton.json").string())) {
    try {
      for (const auto& j : Json::parse(*sk)["joints"])
        parents.push_back(j["parent_index"].get<int>());
    } catch (const std::exception& e) {
      return dataLoss(str((gt / "skeleton.json").string(), ": ", e.what()));
    }
  }
  const int n = static_cast<int>(folder->cameras.size());
  const int cols = std::min(std::max(1, options.columns), n);
  const int rows = (n + cols - 1) / cols;
  const Camera& c0 = folder->cameras[0];
  const int tw = options.tileWidth;
  const double scale = double(tw) / c0.width;
  const int th = static_cast<int>(std::lround(c0.height * scale));
  cv::Mat sheet(rows * th, cols * tw, CV_8UC3, cv::Scalar(40, 40, 40));
  for (int v = 0; v < n; ++v) {
    const Camera& cam = folder->cameras[static_cast<size_t>(v)];
    auto img = readCaptureImage(*folder, v, options.frame);
    if (!img) return img.status();
    if (options.layer == "mask" || options.layer == "labels") {
      const std::string path =
          groundTruthPath(dir, cam.name, options.layer, options.frame);
      cv::Mat layer = cv::imread(path, cv::IMREAD_GRAYSCALE);
      if (layer.empty() || layer.size() != img->size())
        return notFound(str(path, ": missing or unreadable"));
      for (int r = 0; r < layer.rows; ++r)
        for (int c = 0; c < layer.cols; ++c) {
          const uchar x = layer.at<uchar>(r, c);
          img->at<cv::Vec3b>(r, c) = options.layer == "mask" ? cv::Vec3b(x, x, x) : labelColour(x);
        }
    } else if (options.layer != "colour") {
      return invalidArgument(str("layer '", options.layer, "': expected colour, mask or labels"));
    }
    const double s = double(tw) / cam.width;
    cv::Mat tile;
    cv::resize(*img, tile, cv::Size(tw, static_cast<int>(std::lround(cam.height * s))), 0, 0,
               cv::INTER_AREA);
    auto P = [&](const Json& px) {
      return cv::Point2d((px[0].get<double>() + 0.5) * s - 0.5,
                         (px[1].get<double>() + 0.5) * s - 0.5);
    };
    const std::string maskPath =
        groundTruthPath(dir, cam.name, "mask", options.frame);
    if (options.drawMaskOutline && fs::exists(maskPath)) {
      cv::Mat mask = cv::imread(maskPath, cv::IMREAD_GRAYSCALE);
      if (!mask.empty()) {
        cv::Mat small;
        cv::resize(mask, small, tile.size(), 0, 0, cv::INTER_NEAREST);
        std::vector<std::vector<cv::Point>> contours;
        cv::findContours(small, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
        cv::drawContours(tile, contours, -1, cv::Scalar(0, 255, 255), 1, cv::LINE_8);
      }
    }
    const std::string lmPath =
        groundTruthPath(dir, cam.name, "landmarks", options.frame);
    if (auto text = readFile(lmPath)) {
      try {
        Json lm = Json::parse(*text);
        const Json& joints = lm["joints"];
        for (size_t i = 0; i < joints.size() && i < parents.size(); ++i) {
          if (parents[i] < 0 || !joints[i]["in_image"].get<bool>()) continue;
          const Json& pj = joints[static_cast<size_t>(parents[i])];
          if (!pj["in_image"].get<bool>()) continue;
          cv::line(tile, P(joints[i]["pixel"]), P(pj["pixel"]), cv::Scalar(0, 220, 0), 2,
                   cv::LINE_AA);
        }
        for (const auto& j : joints)
          if (j["in_image"].get<bool>())
            cv::circle(tile, P(j["pixel"]), 3, cv::Scalar(0, 0, 255), -1, cv::LINE_AA);
        for (const auto& l : lm["landmarks"]) {
          if (!l["in_image"].get<bool>()) continue;
          const cv::Point2d p = P(l["pixel"]);
          const bool vis = l["visible"].get<bool>();
          cv::drawMarker(tile, p, vis ? cv::Scalar(255, 0, 255) : cv::Scalar(160, 120, 160),
                         cv::MARKER_CROSS, 9, 2, cv::LINE_AA);
          cv::putText(tile, l["name"].get<std::string>(), p + cv::Point2d(4, -3),
                      cv::FONT_HERSHEY_PLAIN, 0.7, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
        }
      } catch (const std::exception& e) {
        return dataLoss(str(lmPath, ": ", e.what()));
      }
    }
    cv::putText(tile, str(cam.name, "  frame ", options.frame), cv::Point(6, 16),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    const int r = v / cols, c = v % cols;
    cv::Rect roi(c * tw, r * th, tile.cols, std::min(tile.rows, th));
    tile(cv::Rect(0, 0, roi.width, roi.height)).copyTo(sheet(roi));
  }
  return sheet;
}

}  // namespace modelcap
