#include "modelcap/evaluation/avatar_eval.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/evaluation/metrics.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/studio/studio_capture.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// The true joint centres of `frame`: joints.jsonl's line for it, else skeleton.json (rest).
// `rest` tells whether they equal the rest skeleton (the subject mesh is in the rest pose).
Result<std::map<std::string, Eigen::Vector3d>> readTrueJoints(const std::string& dir, int frame,
                                                              bool* rest) {
  std::map<std::string, Eigen::Vector3d> restJoints, frameJoints;
  const std::string skel = dir + "/groundtruth/skeleton.json";
  std::ifstream in(skel);
  if (!in) return notFound(str(skel, ": missing"));
  try {
    const Json j = Json::parse(in);
    for (const auto& jt : j.at("joints")) {
      const auto& c = jt.at("center");
      restJoints[jt.at("name").get<std::string>()] =
          Eigen::Vector3d(c.at(0).get<double>(), c.at(1).get<double>(), c.at(2).get<double>());
    }
  } catch (const std::exception& e) {
    return invalidArgument(str(skel, ": unexpected content (", e.what(), ")"));
  }
  std::ifstream lines(dir + "/groundtruth/joints.jsonl");
  std::string line;
  while (lines && std::getline(lines, line)) {
    try {
      const Json j = Json::parse(line);
      if (j.value("frame", -1) != frame) continue;
      for (const auto& [name, v] : j.at("joints").items()) {
        const auto& p = v.at("position");
        frameJoints[name] =
            Eigen::Vector3d(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>());
      }
      break;
    } catch (const std::exception& e) {
      return invalidArgument(
          str(dir, "/groundtruth/joints.jsonl: unexpected content (", e.what(), ")"));
    }
  }
  *rest = true;
  if (frameJoints.empty()) return restJoints;
  for (const auto& [name, p] : frameJoints) {
    auto it = restJoints.find(name);
    if (it == restJoints.end() || (it->second - p).norm() > 1e-3) *rest = false;
  }
  return frameJoints;
}

enum class Figure { kIou, kPsnr, kInteriorPsnr };
double meanOf(const std::vector<AvatarViewEvaluation>& v, bool used, Figure f) {
  double s = 0;
  int n = 0;
  for (const auto& e : v) {
    if (e.used != used) continue;
    if (f != Figure::kIou && !e.hasPsnr) continue;
    s += f == Figure::kIou ? e.iou : f == Figure::kPsnr ? e.psnrDb : e.interiorPsnrDb;
    ++n;
  }
  return n ? s / n : 0;
}

}  // namespace

double AvatarEvaluation::meanIou(bool used) const {
  return meanOf(views, used, Figure::kIou);
}
double AvatarEvaluation::meanPsnr(bool used, bool interior) const {
  return meanOf(views, used, interior ? Figure::kInteriorPsnr : Figure::kPsnr);
}
double AvatarEvaluation::worstIou(bool used) const {
  double w = 1;
  bool any = false;
  for (const auto& e : views) {
    if (e.used != used) continue;
    w = std::min(w, e.iou);
    any = true;
  }
  return any ? w : 0;
}

Result<AvatarEvaluation> evaluateAvatar(const std::string& dir, const Avatar& avatar,
                                        const AvatarEvalOptions& o) {
  if (!avatar.built()) {
    return failedPrecondition(
        str("the avatar is FAILED (", avatar.reason, "): nothing to measure"));
  }
  auto folder = openCaptureFolder(dir);
  if (!folder.isOk()) return folder.status();
  if (o.frame < 0 || o.frame >= folder->frames) {
    return invalidArgument(
        str(dir, ": has ", folder->frames, " frame(s); --frame ", o.frame, " is not one of them"));
  }
  AvatarEvaluation e;
  fs::path norm = fs::path(dir).lexically_normal();
  if (norm.filename().empty()) norm = norm.parent_path();
  e.capture = norm.filename().string();
  e.status = avatar.status;
  Renderer renderer;
  const RenderMesh shape = toRenderMesh(avatar.mesh);
  const RenderMesh textured = toRenderMesh(avatar.mesh, avatar.texture);
  RenderOptions asSeen;  // lit as the avatar's lighting says (or unlit)
  applyAvatarLighting(avatar, &asSeen);
  bool segmented = false, noPsnr = false;
  for (size_t v = 0; v < folder->cameras.size(); ++v) {
    const Camera& cam = folder->cameras[v];
    AvatarViewEvaluation ve;
    ve.view = cam.name;
    const auto role = orthogonalRole(cam, AvatarBuilderOptions{}.maxRoleAngleDeg);
    ve.role = role ? toString(*role) : "";
    ve.used = std::find(avatar.views.begin(), avatar.views.end(), cam.name) != avatar.views.end();
    auto image = readCaptureImage(*folder, static_cast<int>(v), o.frame);
    if (!image.isOk()) return image.status();
    cv::Mat truth;
    const std::string maskPath = groundTruthPath(dir, cam.name, "mask", o.frame);
    if (fs::exists(maskPath)) {
      truth = cv::imread(maskPath, cv::IMREAD_GRAYSCALE);
      if (truth.empty() || truth.size() != image->size()) {
        return invalidArgument(str(maskPath, ": not a ", cam.width, "x", cam.height, " grey PNG"));
      }
      ve.iouAgainstTruth = true;
    } else {
      Segmenter seg(o.segmenter);
      Segmentation s;
      seg.segment(*image, &s);
      truth = s.mask.empty() ? cv::Mat::zeros(image->size(), CV_8U) : s.mask;
      segmented = true;
    }
    RenderOutput out;
    MC_RETURN_IF_ERROR(renderer.render(shape, cam, RenderOptions{}, &out));
    ve.iou = maskIou(out.mask, truth);
    if (ve.iouAgainstTruth) {
      MC_RETURN_IF_ERROR(renderer.render(textured, cam, asSeen, &out));
      // Equal images read as 99 dB (a finite figure for the tables and the JSON).
      ve.psnrDb = std::min(99.0, psnr(out.colour, *image, truth));
      cv::Mat interior;
      cv::erode(
          truth, interior,
          cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * o.rimPx + 1, 2 * o.rimPx + 1)));
      ve.interiorPsnrDb = std::min(99.0, psnr(out.colour, *image, interior));
      ve.hasPsnr = true;
    } else {
      noPsnr = true;
    }
    e.views.push_back(ve);
  }
  if (segmented) {
    e.notes.push_back(
        "views without groundtruth/<view>/mask: IoU against the segmenter's silhouette");
  }
  if (noPsnr) e.notes.push_back("views without a true mask: no colour error (PSNR)");

  bool rest = true;
  auto joints = readTrueJoints(dir, o.frame, &rest);
  if (!joints.isOk()) {
    e.notes.push_back(str("no joint error: ", joints.status().message()));
  } else {
    double sum = 0;
    for (const auto& j : avatar.skeleton.joints()) {
      auto it = joints->find(j.name);
      if (it == joints->end()) continue;
      const double mm = 1000.0 * (it->second - j.center).norm();
      e.jointErrorMm.emplace_back(j.name, mm);
      sum += mm;
    }
    e.hasJoints = !e.jointErrorMm.empty();
    if (e.hasJoints) e.jointMeanMm = sum / static_cast<double>(e.jointErrorMm.size());
    if (!rest)
      e.notes.push_back(
          str("frame ", o.frame, " is not the subject's rest pose: joints compared in that frame"));
  }
  const std::string obj = dir + "/groundtruth/subject.obj";
  if (!fs::exists(obj)) {
    e.notes.push_back("no groundtruth/subject.obj: no surface distance");
  } else if (!rest) {
    e.notes.push_back(str("no surface distance: the subject's mesh is its rest pose, frame ",
                          o.frame, " is not"));
  } else {
    auto truthMesh = readObj(obj);
    if (!truthMesh.isOk()) return truthMesh.status();
    const double tall = boundingBox(*truthMesh).size().y();
    if (!(tall > 0.3 && tall < 3.0)) {
      return invalidArgument(
          str(obj, ": ", tall, " units tall: not a person in metres (give the mesh in metres)"));
    }
    const auto a2t = surfaceDistances(avatar.mesh, *truthMesh, o.surfaceSamples);
    const auto t2a = surfaceDistances(*truthMesh, avatar.mesh, o.surfaceSamples);
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? 0.0 : s / static_cast<double>(v.size());
    };
    e.hasSurface = true;
    e.avatarToTruthMeanMm = 1000 * mean(a2t);
    e.avatarToTruthP95Mm = 1000 * quantile(a2t, 0.95);
    e.truthToAvatarMeanMm = 1000 * mean(t2a);
    e.truthToAvatarP95Mm = 1000 * quantile(t2a, 0.95);
  }
  return e;
}

std::string formatAvatarEvaluation(const AvatarEvaluation& e) {
  std::ostringstream o;
  o << "avatar of " << e.capture << " (" << toString(e.status) << ")\n\n";
  o << "view      role    used  IoU     PSNR dB  interior\n";
  for (const auto& v : e.views) {
    std::string name = v.view;
    name.resize(std::max<size_t>(name.size(), 9), ' ');
    std::string role = v.role.empty() ? "-" : v.role;
    role.resize(std::max<size_t>(role.size(), 7), ' ');
    o << name << " " << role << " " << (v.used ? "yes " : "no  ") << "  " << toFixed(v.iou, 4)
      << (v.iouAgainstTruth ? " " : "*") << "  " << (v.hasPsnr ? toFixed(v.psnrDb, 2) : "-   ")
      << "    " << (v.hasPsnr ? toFixed(v.interiorPsnrDb, 2) : "-") << "\n";
  }
  auto line = [&](const char* what, bool used) {
    bool any = false;
    for (const auto& v : e.views) any = any || v.used == used;
    if (!any) return;
    o << what << ": IoU mean " << toFixed(e.meanIou(used), 4) << ", worst "
      << toFixed(e.worstIou(used), 4);
    if (e.meanPsnr(used) > 0) {
      o << "; PSNR mean " << toFixed(e.meanPsnr(used), 2) << " dB (interior "
        << toFixed(e.meanPsnr(used, true), 2) << " dB)";
    }
    o << "\n";
  };
  o << "\n";
  line("used views    ", true);
  line("held-out views", false);
  if (e.hasSurface) {
    o << "\nsurface distance, avatar -> subject: mean " << toFixed(e.avatarToTruthMeanMm, 1)
      << " mm, p95 " << toFixed(e.avatarToTruthP95Mm, 1) << " mm\n"
      << "surface distance, subject -> avatar: mean " << toFixed(e.truthToAvatarMeanMm, 1)
      << " mm, p95 " << toFixed(e.truthToAvatarP95Mm, 1) << " mm\n";
  }
  if (e.hasJoints) {
    o << "\njoint centres: mean " << toFixed(e.jointMeanMm, 1) << " mm\n";
    for (const auto& [name, mm] : e.jointErrorMm) {
      std::string n = name;
      n.resize(std::max<size_t>(n.size(), 14), ' ');
      o << "  " << n << toFixed(mm, 1) << " mm\n";
    }
  }
  for (const auto& n : e.notes) o << "note: " << n << "\n";
  return o.str();
}

std::string avatarEvaluationJson(const AvatarEvaluation& e) {
  Json j;
  j["capture"] = e.capture;
  j["status"] = toString(e.status);
  Json views = Json::array();
  for (const auto& v : e.views) {
    Json x{{"view", v.view},
           {"role", v.role},
           {"used", v.used},
           {"iou", v.iou},
           {"iou_against_truth", v.iouAgainstTruth}};
    if (v.hasPsnr) {
      x["psnr_db"] = v.psnrDb;
      x["interior_psnr_db"] = v.interiorPsnrDb;
    }
    views.push_back(x);
  }
  j["views"] = views;
  j["used_iou_mean"] = e.meanIou(true);
  j["held_out_iou_mean"] = e.meanIou(false);
  j["held_out_iou_worst"] = e.worstIou(false);
  j["held_out_psnr_mean"] = e.meanPsnr(false);
  j["held_out_interior_psnr_mean"] = e.meanPsnr(false, true);
  if (e.hasSurface) {
    j["surface"] = {{"avatar_to_truth_mean_mm", e.avatarToTruthMeanMm},
                    {"avatar_to_truth_p95_mm", e.avatarToTruthP95Mm},
                    {"truth_to_avatar_mean_mm", e.truthToAvatarMeanMm},
                    {"truth_to_avatar_p95_mm", e.truthToAvatarP95Mm}};
  }
  if (e.hasJoints) {
    Json jj = Json::object();
    for (const auto& [name, mm] : e.jointErrorMm) jj[name] = mm;
    j["joints_mm"] = jj;
    j["joint_mean_mm"] = e.jointMeanMm;
  }
  j["notes"] = e.notes;
  return j.dump() + "\n";
}

}  // namespace modelcap
