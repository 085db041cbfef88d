#include "modelcap/evaluation/tracking_eval.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/body/kinematics.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/evaluation/metrics.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/render/render.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/studio/studio_capture.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

struct TruthFrame {
  std::map<std::string, Eigen::Vector3d> position;
  std::map<std::string, Eigen::Matrix3d> rotation;  // local (H-Anim Joint rotation)
};

Eigen::Vector3d vec3(const Json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}

}  // namespace

Result<TrackingEvaluation> evaluateTracking(const std::string& dir,
                                            const std::vector<msgs::BodyPose>& poses,
                                            const Avatar* avatar,
                                            const std::function<void(int, int)>& progress) {
  TrackingEvaluation e;
  fs::path norm = fs::path(dir).lexically_normal();
  if (norm.filename().empty()) norm = norm.parent_path();
  e.capture = norm.filename().string();
  if (poses.empty())
    return invalidArgument("no poses to evaluate (the recording holds no /pose message)");
  // The truth: per-frame joint positions and local rotations, and the rest skeleton.
  const std::string jl = dir + "/groundtruth/joints.jsonl";
  std::ifstream in(jl);
  if (!in)
    return notFound(str(jl, ": missing: the folder has no studio ground truth to compare with"));
  std::map<int, TruthFrame> truth;
  std::string line;
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    try {
      const Json j = Json::parse(line);
      TruthFrame t;
      for (const auto& [name, v] : j.at("joints").items()) {
        t.position[name] = vec3(v.at("position"));
        const auto& r = v.at("rotation");
        Eigen::Matrix3d R;
        for (int k = 0; k < 9; ++k) R(k / 3, k % 3) = r.at(k).get<double>();
        t.rotation[name] = R;
      }
      truth[j.at("frame").get<int>()] = std::move(t);
    } catch (const std::exception& ex) {
      return invalidArgument(str(jl, ":", lineNo, ": unexpected content (", ex.what(), ")"));
    }
  }
  // The true skeleton, for the truth's anatomical angles.
  std::map<std::string, Eigen::Vector3d> centres, sites;
  try {
    std::ifstream sf(dir + "/groundtruth/skeleton.json");
    const Json sj = Json::parse(sf);
    for (const auto& j : sj.at("joints"))
      centres[j.at("name").get<std::string>()] = vec3(j.at("center"));
    for (const auto& s : sj.at("sites"))
      sites[s.at("name").get<std::string>()] = vec3(s.at("position"));
  } catch (const std::exception& ex) {
    return invalidArgument(
        str(dir, "/groundtruth/skeleton.json: unexpected content (", ex.what(), ")"));
  }
  Skeleton sk = Skeleton::capture();
  MC_RETURN_IF_ERROR(sk.setCenters(centres, false));
  MC_RETURN_IF_ERROR(sk.setSites(sites, true));
  const KinematicModel model(sk, DofSet::kFull);

  // The reprojection: the avatar's model in the poses' DOF set, the views with true masks.
  std::optional<KinematicModel> avatarModel;
  std::vector<Camera> maskViews;
  Renderer renderer;
  if (avatar) {
    if (!avatar->built())
      return failedPrecondition(str("the avatar is FAILED (", avatar->reason, ")"));
    const DofSet set = poses.front().dof_set() == "full" ? DofSet::kFull : DofSet::kPaper21;
    avatarModel.emplace(avatar->skeleton, set);
    auto folder = openCaptureFolder(dir);
    if (!folder.isOk()) return folder.status();
    for (const Camera& cam : folder->cameras) {
      if (fs::exists(groundTruthPath(dir, cam.name, "mask",
                                     static_cast<int>(poses.front().header().seq())))) {
        maskViews.push_back(cam);
        e.reprojection.push_back({cam.name});
      }
    }
    if (maskViews.empty())
      e.notes.push_back("no view has groundtruth/<view>/mask: no reprojection IoU");
  } else {
    e.notes.push_back("no avatar given: no reprojection IoU");
  }

  std::map<std::string, std::pair<double, int>> jointSum, angleSum;
  double total = 0;
  int done = 0;
  for (const auto& p : poses) {
    if (progress) progress(done++, static_cast<int>(poses.size()));
    const int f = static_cast<int>(p.header().seq());
    auto it = truth.find(f);
    if (it == truth.end()) {
      e.notes.push_back(str("pose of frame ", f, " has no ground truth: not scored"));
      continue;
    }
    if (p.status() == msgs::BodyPose::STATUS_LOST) ++e.lost;
    if (p.status() == msgs::BodyPose::STATUS_UNCERTAIN) ++e.uncertain;
    double sum = 0;
    int n = 0;
    for (const auto& j : p.joints()) {
      auto t = it->second.position.find(j.name());
      if (t == it->second.position.end()) continue;
      const double mm = 1000 * (Eigen::Vector3d(j.x(), j.y(), j.z()) - t->second).norm();
      auto& js = jointSum[j.name()];
      js.first += mm;
      ++js.second;
      sum += mm;
      ++n;
    }
    if (n == 0) return invalidArgument(str("pose of frame ", f, " names no H-Anim joint"));
    const double frameMm = sum / n;
    e.frameMm.push_back(frameMm);
    total += frameMm;
    if (frameMm > e.worstFrameMm) {
      e.worstFrameMm = frameMm;
      e.worstFrame = f;
    }
    // The avatar at this pose in each view with a true mask.
    if (avatarModel && !maskViews.empty()) {
      auto pose = poseFromMessage(p, *avatarModel);
      if (!pose.isOk()) return pose.status();
      const RenderMesh posed = toRenderMesh(skin(avatar->mesh, *avatarModel, *pose));
      for (size_t v = 0; v < maskViews.size(); ++v) {
        const std::string path = groundTruthPath(dir, maskViews[v].name, "mask", f);
        const cv::Mat truthMask = cv::imread(path, cv::IMREAD_GRAYSCALE);
        if (truthMask.empty() || truthMask.cols != maskViews[v].width ||
            truthMask.rows != maskViews[v].height) {
          return invalidArgument(str(path, ": missing or not a ", maskViews[v].width, "x",
                                     maskViews[v].height, " grey PNG"));
        }
        RenderOutput out;
        MC_RETURN_IF_ERROR(renderer.render(posed, maskViews[v], RenderOptions{}, &out));
        const double iou = maskIou(out.mask, truthMask);
        auto& r = e.reprojection[v];
        r.meanIou += iou;
        ++r.frames;
        if (iou < r.worstIou) {
          r.worstIou = iou;
          r.worstFrame = f;
        }
      }
    }
    // Angles: the truth's local rotations onto the true skeleton's DOFs.
    const auto& tr = it->second;
    const Eigen::Vector3d c0 = sk.joint(0).center;
    auto r0 = tr.rotation.find("HumanoidRoot");
    auto p0 = tr.position.find("HumanoidRoot");
    if (r0 == tr.rotation.end() || p0 == tr.position.end()) continue;
    const SE3 root(r0->second, p0->second - r0->second * c0);
    const Pose truePose = model.poseFromLocalRotations(root, tr.rotation);
    for (const auto& a : p.angles()) {
      const auto want = model.anatomical(truePose, a.name());
      if (!want) continue;
      double d = std::remainder(a.radians() - *want, 2 * M_PI);
      auto& as = angleSum[a.name()];
      as.first += std::abs(d) * 180 / M_PI;
      ++as.second;
    }
  }
  if (progress) progress(done, static_cast<int>(poses.size()));
  for (auto& r : e.reprojection)
    if (r.frames) r.meanIou /= r.frames;
  e.frames = static_cast<int>(e.frameMm.size());
  if (e.frames == 0) return invalidArgument("no pose matches a frame of the ground truth");
  e.mpjpeMm = total / e.frames;
  for (int j = 0; j < sk.size(); ++j) {
    auto it = jointSum.find(sk.joint(j).name);
    if (it != jointSum.end())
      e.jointMm.emplace_back(it->first, it->second.first / it->second.second);
  }
  for (const Dof& d : model.dofs()) {
    auto it = angleSum.find(d.name);
    if (it != angleSum.end()) e.angleDeg.emplace_back(d.name, it->second.first / it->second.second);
  }
  double pro = 0;
  int pn = 0;
  for (const auto& [name, deg] : e.angleDeg) {
    if (name == "l_elbow.pronation" || name == "r_elbow.pronation") {
      pro += deg;
      ++pn;
    }
  }
  e.hasPronation = pn > 0;
  e.pronationDeg = pn ? pro / pn : 0;
  if (!e.hasPronation)
    e.notes.push_back("the poses carry no forearm pronation (the 21-DOF model has none)");
  return e;
}

std::string formatTrackingEvaluation(const TrackingEvaluation& e) {
  std::ostringstream o;
  o << "tracking of " << e.capture << ": " << e.frames << " frames, " << e.lost << " LOST, "
    << e.uncertain << " UNCERTAIN\n\n"
    << "MPJPE mean " << toFixed(e.mpjpeMm, 1) << " mm, worst frame " << e.worstFrame << " at "
    << toFixed(e.worstFrameMm, 1) << " mm\n\njoints (mean error):\n";
  for (const auto& [name, mm] : e.jointMm) {
    std::string n = name;
    n.resize(std::max<size_t>(n.size(), 16), ' ');
    o << "  " << n << toFixed(mm, 1) << " mm\n";
  }
  o << "\nangles (mean |error|):\n";
  for (const auto& [name, deg] : e.angleDeg) {
    std::string n = name;
    n.resize(std::max<size_t>(n.size(), 24), ' ');
    o << "  " << n << toFixed(deg, 1) << " deg\n";
  }
  if (!e.reprojection.empty()) {
    o << "\nreprojection IoU (the avatar at the tracked pose against the true mask):\n";
    for (const auto& r : e.reprojection) {
      std::string n = r.view;
      n.resize(std::max<size_t>(n.size(), 10), ' ');
      o << "  " << n << "mean " << toFixed(r.meanIou, 4) << ", worst " << toFixed(r.worstIou, 4)
        << " (frame " << r.worstFrame << ")\n";
    }
  }
  if (e.hasPronation)
    o << "\nforearm pronation: mean |error| " << toFixed(e.pronationDeg, 1) << " deg\n";
  for (const auto& n : e.notes) o << "note: " << n << "\n";
  return o.str();
}

std::string trackingEvaluationJson(const TrackingEvaluation& e) {
  Json j;
  j["capture"] = e.capture;
  j["frames"] = e.frames;
  j["lost"] = e.lost;
  j["uncertain"] = e.uncertain;
  j["mpjpe_mm"] = e.mpjpeMm;
  j["worst_frame_mm"] = e.worstFrameMm;
  j["worst_frame"] = e.worstFrame;
  j["frame_mm"] = e.frameMm;
  Json joints = Json::object(), angles = Json::object();
  for (const auto& [n, v] : e.jointMm) joints[n] = v;
  for (const auto& [n, v] : e.angleDeg) angles[n] = v;
  j["joints_mm"] = joints;
  j["angles_deg"] = angles;
  if (e.hasPronation) j["pronation_deg"] = e.pronationDeg;
  Json views = Json::object();
  for (const auto& r : e.reprojection)
    views[r.view] = {{"mean", r.meanIou}, {"worst", r.worstIou}, {"worst_frame", r.worstFrame}};
  j["reprojection_iou"] = views;
  j["notes"] = e.notes;
  return j.dump() + "\n";
}

}  // namespace modelcap
