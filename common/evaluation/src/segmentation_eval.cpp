#include "modelcap/evaluation/segmentation_eval.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "modelcap/core/strings.hpp"
#include "modelcap/features/front_end.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/studio/studio_capture.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

Result<Json> readJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return notFound(str(path, ": cannot open"));
  try {
    return Json::parse(in);
  } catch (const std::exception& e) {
    return invalidArgument(str(path, ": not valid JSON (", e.what(), ")"));
  }
}

Result<cv::Mat> readGrey(const std::string& path, cv::Size size) {
  if (!fs::exists(path)) return notFound(str(path, ": missing"));
  cv::Mat m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (m.empty()) return invalidArgument(str(path, ": cannot be decoded as an image"));
  if (m.size() != size) {
    return invalidArgument(
        str(path, ": is ", m.cols, "x", m.rows, ", the view is ", size.width, "x", size.height));
  }
  return m;
}

// The layers of ground truth one view of one frame has; each may be missing (hand-made
// masks, another renderer): what is there is scored, what is not is skipped and said.
struct Truth {
  cv::Mat mask, labels;  // empty when missing
  bool hasLandmarks = false;
  std::map<std::string, std::pair<cv::Point2d, bool>> landmarks;  // name -> pixel, seen
};

// `withLabels`: the studio's part labels are read only with groundtruth/labels.json (what
// their ids mean). A layer's file that is there but wrong is an error.
Result<Truth> readTruth(const std::string& dir, const std::string& view, int frame, cv::Size size,
                        bool withLabels) {
  Truth t;
  const std::string maskPath = groundTruthPath(dir, view, "mask", frame);
  if (fs::exists(maskPath)) {
    auto mask = readGrey(maskPath, size);
    if (!mask.isOk()) return mask.status();
    t.mask = *mask;
  }
  const std::string labelsPath = groundTruthPath(dir, view, "labels", frame);
  if (withLabels && fs::exists(labelsPath)) {
    auto labels = readGrey(labelsPath, size);
    if (!labels.isOk()) return labels.status();
    t.labels = *labels;
  }
  const std::string lmPath = groundTruthPath(dir, view, "landmarks", frame);
  if (!fs::exists(lmPath)) return t;
  t.hasLandmarks = true;
  auto j = readJson(lmPath);
  if (!j.isOk()) return j.status();
  try {
    for (const auto& l : (*j).at("landmarks")) {
      const auto& px = l.at("pixel");
      // Seen: in the image and not hidden behind the body. A point on the silhouette's rim
      // often falls just off the mask (nothing in front of it), so "visible" (the surface at
      // its pixel is the point) only decides for points on the mask.
      const bool seen =
          l.value("in_image", false) && (l.value("visible", false) || !l.value("on_mask", false));
      t.landmarks[l.at("name").get<std::string>()] = {
          cv::Point2d(px.at(0).get<double>(), px.at(1).get<double>()), seen};
    }
  } catch (const std::exception& e) {
    return invalidArgument(str(lmPath, ": unexpected content (", e.what(), ")"));
  }
  return t;
}

bool isHead(const std::string& s) {
  return s == "skull" || s == "c4";
}

BodyPart partOfSegment(const std::string& s, bool above) {
  if (isHead(s)) return BodyPart::kHead;
  auto has = [&](const char* k) { return s.find(k) != std::string::npos; };
  const bool left = s.rfind("l_", 0) == 0, right = s.rfind("r_", 0) == 0;
  if (has("arm") || has("hand")) {
    return left ? BodyPart::kLeftArm : right ? BodyPart::kRightArm : BodyPart::kNone;
  }
  if (has("thigh") || has("calf") || has("foot")) {
    return left ? BodyPart::kLeftLeg : right ? BodyPart::kRightLeg : BodyPart::kNone;
  }
  if (s == "background" || s.empty()) return BodyPart::kNone;
  return above ? BodyPart::kShoulders : BodyPart::kTorso;  // c7, pelvis and other trunk parts
}

}  // namespace

cv::Mat truthParts(const cv::Mat& studioLabels, const std::vector<std::string>& segmentOfId,
                   double armpitRow) {
  cv::Mat out = cv::Mat::zeros(studioLabels.size(), CV_8U);
  for (int y = 0; y < studioLabels.rows; ++y) {
    const uint8_t* l = studioLabels.ptr<uint8_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    const bool above = y < armpitRow;
    for (int x = 0; x < studioLabels.cols; ++x) {
      if (!l[x] || l[x] >= segmentOfId.size()) continue;
      o[x] = static_cast<uint8_t>(partOfSegment(segmentOfId[l[x]], above));
    }
  }
  return out;
}

Result<std::vector<ViewEvaluation>> evaluateCapture(const std::string& dir,
                                                    const SegmentationEvalOptions& options,
                                                    const std::function<void(int, int)>& progress) {
  if (auto s = options.segmenter.validate(); !s.isOk()) return s;
  if (auto s = options.features.validate(); !s.isOk()) return s;
  CaptureOpenOptions oo;
  oo.views = options.views;
  auto folder = openCaptureFolder(dir, oo);
  if (!folder.isOk()) return folder.status();
  // The folder's name ("cap" for "cap", "cap/" or "./cap/.").
  fs::path norm = fs::path(dir).lexically_normal();
  if (norm.filename().empty()) norm = norm.parent_path();
  const std::string captureName = norm.filename().string();
  const bool hasLabelIds = fs::exists(dir + "/groundtruth/labels.json");
  std::vector<std::string> segmentOfId;
  std::string realism;
  if (auto info = readJson(dir + "/groundtruth/info.json"); info.isOk()) {
    realism = info->value("realism", "");
  }
  if (hasLabelIds) {
    auto labels = readJson(dir + "/groundtruth/labels.json");
    if (!labels.isOk()) return labels.status();
    try {
      for (const auto& l : (*labels).at("labels")) {
        const size_t id = l.at("id").get<size_t>();
        if (id > 255)
          return invalidArgument(str(dir, "/groundtruth/labels.json: id ", id, " > 255"));
        if (segmentOfId.size() <= id) segmentOfId.resize(id + 1);
        segmentOfId[id] = l.at("segment").get<std::string>();
      }
    } catch (const std::exception& e) {
      return invalidArgument(
          str(dir, "/groundtruth/labels.json: unexpected content (", e.what(), ")"));
    }
  }
  if (!options.overlayDir.empty()) {
    std::error_code ec;
    fs::create_directories(options.overlayDir, ec);
    if (ec) return invalidArgument(str(options.overlayDir, ": cannot create (", ec.message(), ")"));
  }

  const int first = std::max(0, options.firstFrame);
  const int last =
      options.maxFrames < 0 ? folder->frames : std::min(folder->frames, first + options.maxFrames);
  if (first >= folder->frames) {
    return invalidArgument(
        str(dir, ": has ", folder->frames, " frame(s); --first ", first, " is past the end"));
  }
  const int nViews = static_cast<int>(folder->cameras.size());
  std::vector<Segmenter> segmenters;
  for (int v = 0; v < nViews; ++v) segmenters.emplace_back(options.segmenter);
  const FeatureDetector detector(options.features);
  std::vector<ViewEvaluation> results;
  int done = 0;
  const int total = (last - first) * nViews;
  for (int f = first; f < last; ++f) {
    std::vector<cv::Mat> images(static_cast<size_t>(nViews));
    for (int v = 0; v < nViews; ++v) {
      auto img = readCaptureImage(*folder, v, f);
      if (!img.isOk()) return img.status();
      images[static_cast<size_t>(v)] = *img;
    }
    const std::vector<FrontEndView> front =
        runFrontEnd(images, folder->cameras, &segmenters, detector);
    for (int v = 0; v < nViews; ++v) {
      const Camera& cam = folder->cameras[static_cast<size_t>(v)];
      const Segmentation& seg = front[static_cast<size_t>(v)].segmentation;
      const ViewFeatures& ft = front[static_cast<size_t>(v)].features;
      ViewEvaluation e;
      e.capture = captureName;
      e.view = cam.name;
      e.role = ft.role;
      e.frame = f;
      e.realism = realism;
      e.segmentStatus = seg.status;
      e.featureStatus = ft.status;
      e.reason = ft.reason;
      auto truth = readTruth(dir, cam.name, f, cv::Size(cam.width, cam.height), hasLabelIds);
      if (!truth.isOk()) return truth.status();
      e.hasTruth = !truth->mask.empty();
      e.hasLandmarks = truth->hasLandmarks;
      e.hasParts = e.hasTruth && !truth->labels.empty();
      if (e.hasTruth) {
        const cv::Mat est = seg.mask.empty() ? cv::Mat::zeros(truth->mask.size(), CV_8U) : seg.mask;
        e.iou = maskIou(est, truth->mask);
        e.boundary = boundaryError(est, truth->mask);
        for (Landmark l : ft.reported) {
          const auto it = truth->landmarks.find(toString(l));
          const FeaturePoint& p = ft.point(l);
          if (it == truth->landmarks.end() || !it->second.second || p.confidence <= 0) continue;
          const auto k = static_cast<size_t>(l);
          e.evaluated[k] = true;
          e.estimated[k] = !p.found;
          e.errorPx[k] = std::hypot(p.pixel.x - it->second.first.x, p.pixel.y - it->second.first.y);
        }
        double pitRow = 0;
        int pits = 0;
        for (const char* n : {"l_armpit", "r_armpit"}) {
          if (auto it = truth->landmarks.find(n); it != truth->landmarks.end()) {
            pitRow += it->second.first.y;
            ++pits;
          }
        }
        pitRow = pits ? pitRow / pits : 0;
        if (e.hasParts && !ft.labels.empty()) {
          const cv::Mat tp = truthParts(truth->labels, segmentOfId, pitRow);
          cv::Mat both;
          cv::bitwise_and(est != 0, truth->mask != 0, both);
          const LabelCounts c = countLabels(ft.labels, tp, both);
          e.partAccuracy = c.accuracy();
          e.partPixels = c.pixels();
          for (size_t k = 0; k < kBodyPartCount; ++k) {
            e.partTruth[k] = c.truth[k];
            e.partHit[k] = c.hit[k];
          }
        }
      }
      if (!options.overlayDir.empty()) {
        cv::Mat img = images[static_cast<size_t>(v)].clone();
        drawFeatures(ft, seg.chain, &img);
        const std::string path =
            str(options.overlayDir, "/", captureName, "_", cam.name, "_", frameFileName(f, ".png"));
        if (auto s = writePng(path, img); !s.isOk()) return s;
        if (!ft.labels.empty()) {
          const std::string parts = str(options.overlayDir, "/", captureName, "_", cam.name, "_",
                                        frameFileName(f, "_parts.png"));
          if (auto s = writePng(parts, ft.labels); !s.isOk()) return s;
        }
      }
      results.push_back(std::move(e));
      if (progress) progress(++done, total);
    }
  }
  return results;
}

namespace {

struct Acc {
  double sum = 0, max = 0;
  int n = 0, estimated = 0;
  void add(double v, bool est = false) {
    sum += v;
    max = std::max(max, v);
    ++n;
    estimated += est;
  }
  double mean() const { return n ? sum / n : 0; }
};

bool isExtremity(Landmark l) {
  return l != Landmark::kLeftArmpit && l != Landmark::kRightArmpit && l != Landmark::kCrotch;
}

std::string pad(const std::string& s, size_t w) {
  return s.size() >= w ? s + " " : s + std::string(w - s.size(), ' ');
}

struct Summary {
  Acc iouClean, iouNoisy;  // by realism
  double iouMinClean = 1, iouMinNoisy = 1;
  std::array<Acc, kLandmarkCount> lm;
  int partPixels = 0;
  double partHits = 0;
  int truthViews = 0;
};

Summary summarise(const std::vector<ViewEvaluation>& rs) {
  Summary s;
  for (const auto& r : rs) {
    if (!r.hasTruth) continue;
    ++s.truthViews;
    const bool clean = r.realism.empty() || r.realism == "clean";
    (clean ? s.iouClean : s.iouNoisy).add(r.iou);
    double& mn = clean ? s.iouMinClean : s.iouMinNoisy;
    mn = std::min(mn, r.iou);
    for (int k = 0; k < kLandmarkCount; ++k) {
      if (r.evaluated[static_cast<size_t>(k)]) {
        s.lm[static_cast<size_t>(k)].add(r.errorPx[static_cast<size_t>(k)],
                                         r.estimated[static_cast<size_t>(k)]);
      }
    }
    s.partPixels += r.partPixels;
    s.partHits += r.partAccuracy * r.partPixels;
  }
  return s;
}

// The targets at 640x480, each with its measured value.
struct TargetCheck {
  std::string what;
  bool ok = false;
  std::string value;
};

std::vector<TargetCheck> targetChecks(const Summary& sum) {
  std::vector<TargetCheck> out;
  if (sum.iouClean.n) {
    out.push_back({"IoU >= 0.99, clean realism (mean)", sum.iouClean.mean() >= 0.99,
                   toFixed(sum.iouClean.mean(), 4)});
  }
  if (sum.iouNoisy.n) {
    out.push_back({"IoU >= 0.98, studio/harsh realism (mean)", sum.iouNoisy.mean() >= 0.98,
                   toFixed(sum.iouNoisy.mean(), 4)});
  }
  Acc ext, key;
  for (int k = 0; k < kLandmarkCount; ++k) {
    const Acc& a = sum.lm[static_cast<size_t>(k)];
    Acc& into = isExtremity(static_cast<Landmark>(k)) ? ext : key;
    into.sum += a.sum;
    into.n += a.n;
  }
  if (ext.n) {
    out.push_back(
        {"extremities <= 2 px (mean)", ext.mean() <= 2.0, toFixed(ext.mean(), 2) + " px"});
  }
  if (key.n) {
    out.push_back(
        {"armpits and crotch <= 3 px (mean)", key.mean() <= 3.0, toFixed(key.mean(), 2) + " px"});
  }
  if (sum.partPixels) {
    const double acc = sum.partHits / sum.partPixels;
    out.push_back({"part-label accuracy >= 97 %", acc >= 0.97, toFixed(100 * acc, 2) + " %"});
  }
  return out;
}

}  // namespace

std::string formatEvaluation(const std::vector<ViewEvaluation>& rs) {
  std::ostringstream o;
  std::map<std::string, int> captures;
  for (const auto& r : rs) ++captures[r.capture];
  o << "Evaluated " << rs.size() << " view image(s) of " << captures.size() << " capture(s)\n";
  // What ground truth there was: each layer is scored where it exists.
  int masks = 0, parts = 0, marks = 0;
  for (const auto& r : rs) {
    masks += r.hasTruth;
    parts += r.hasParts;
    marks += r.hasLandmarks && r.hasTruth;
  }
  auto layer = [&](int n, const char* what) {
    return n == 0 ? str("no ", what, " (skipped)") : str(what, " in ", n, " of ", rs.size());
  };
  o << "Ground truth: " << layer(masks, "masks") << "; " << layer(parts, "part labels") << "; "
    << layer(marks, "landmarks") << "\n\n";

  // Segmentation per view name.
  o << "Segmentation (against groundtruth/<view>/mask)\n";
  o << pad("view", 8) << pad("images", 8) << pad("IoU mean", 10) << pad("IoU min", 9)
    << pad("boundary mean px", 18) << "boundary max px\n";
  std::map<std::string, std::vector<const ViewEvaluation*>> byView;
  for (const auto& r : rs) byView[r.view].push_back(&r);
  auto segRow = [&](const std::string& name, const std::vector<const ViewEvaluation*>& v) {
    Acc iou, bm;
    double imin = 1, bmax = 0;
    for (const auto* r : v) {
      if (!r->hasTruth) continue;
      iou.add(r->iou);
      imin = std::min(imin, r->iou);
      bm.add(r->boundary.mean);
      bmax = std::max(bmax, r->boundary.max);
    }
    if (!iou.n) {
      o << pad(name, 8) << pad(std::to_string(v.size()), 8) << "(no ground truth)\n";
      return;
    }
    o << pad(name, 8) << pad(std::to_string(v.size()), 8) << pad(toFixed(iou.mean(), 4), 10)
      << pad(toFixed(imin, 4), 9) << pad(toFixed(bm.mean(), 2), 18) << toFixed(bmax, 2) << "\n";
  };
  std::vector<const ViewEvaluation*> all;
  for (const auto& [name, v] : byView) {
    segRow(name, v);
    all.insert(all.end(), v.begin(), v.end());
  }
  segRow("all", all);

  // Landmarks: mean / max per role.
  o << "\nLandmarks: error in px, mean / max (count; e = estimated, not seen), where the truth "
       "sees the point\n";
  const ViewRole roles[] = {ViewRole::kFront, ViewRole::kBack, ViewRole::kLeft, ViewRole::kRight};
  o << pad("landmark", 12);
  for (ViewRole r : roles) o << pad(toString(r), 20);
  o << pad("all", 20) << "target\n";
  const Summary sum = summarise(rs);
  for (int k = 0; k < kLandmarkCount; ++k) {
    const auto l = static_cast<Landmark>(k);
    o << pad(toString(l), 12);
    for (ViewRole role : roles) {
      Acc a;
      for (const auto& r : rs) {
        if (r.role == role && r.evaluated[static_cast<size_t>(k)]) {
          a.add(r.errorPx[static_cast<size_t>(k)], r.estimated[static_cast<size_t>(k)]);
        }
      }
      o << pad(a.n ? str(toFixed(a.mean(), 2), " / ", toFixed(a.max, 2), " (", a.n,
                         a.estimated ? str(", ", a.estimated, "e") : std::string(), ")")
                   : std::string("-"),
               20);
    }
    const Acc& a = sum.lm[static_cast<size_t>(k)];
    const double target = isExtremity(l) ? 2.0 : 3.0;
    o << pad(a.n ? str(toFixed(a.mean(), 2), " / ", toFixed(a.max, 2), " (", a.n, ")") : "-", 20)
      << "mean <= " << toFixed(target, 0) << " px "
      << (a.n == 0             ? ""
          : a.mean() <= target ? "ok"
                               : "FAIL")
      << "\n";
  }

  // Parts.
  o << "\nParts: label accuracy on the pixels in both masks, and recall per part\n";
  o << pad("view", 8) << pad("accuracy", 10);
  for (int p = 1; p < kBodyPartCount; ++p) o << pad(toString(static_cast<BodyPart>(p)), 11);
  o << "\n";
  auto partRow = [&](const std::string& name, const std::vector<const ViewEvaluation*>& v) {
    double hits = 0;
    int px = 0;
    std::array<int, kBodyPartCount> t{}, h{};
    for (const auto* r : v) {
      hits += r->partAccuracy * r->partPixels;
      px += r->partPixels;
      for (int p = 0; p < kBodyPartCount; ++p) {
        t[static_cast<size_t>(p)] += r->partTruth[static_cast<size_t>(p)];
        h[static_cast<size_t>(p)] += r->partHit[static_cast<size_t>(p)];
      }
    }
    if (!px) return;
    o << pad(name, 8) << pad(toFixed(100.0 * hits / px, 2) + " %", 10);
    for (int p = 1; p < kBodyPartCount; ++p) {
      const auto k = static_cast<size_t>(p);
      o << pad(t[k] ? toFixed(100.0 * h[k] / t[k], 1) + " %" : "-", 11);
    }
    o << "\n";
  };
  for (const auto& [name, v] : byView) partRow(name, v);
  partRow("all", all);

  // Status counts and the most common reasons.
  std::map<std::string, int> status, reasons;
  for (const auto& r : rs) {
    ++status[toString(r.featureStatus)];
    if (r.featureStatus != FeatureStatus::kOk) ++reasons[r.reason];
  }
  o << "\nFeature status:";
  for (const auto& [k, n] : status) o << " " << k << " " << n;
  o << "\n";
  std::vector<std::pair<int, std::string>> top;
  for (const auto& [k, n] : reasons) top.push_back({n, k});
  std::sort(top.rbegin(), top.rend());
  for (size_t i = 0; i < top.size() && i < 5; ++i) {
    o << "  " << top[i].first << " x " << top[i].second << "\n";
  }

  // Targets.
  if (sum.truthViews) {
    o << "\nTargets (issue 5, 640x480):\n";
    auto line = [&](const std::string& what, bool ok, const std::string& value) {
      o << "  " << pad(what, 46) << pad(value, 14) << (ok ? "ok" : "FAIL") << "\n";
    };
    for (const auto& t : targetChecks(sum)) line(t.what, t.ok, t.value);
  }
  return o.str();
}

bool evaluationMeetsTargets(const std::vector<ViewEvaluation>& rs) {
  const Summary s = summarise(rs);
  if (!s.truthViews) return false;
  for (const auto& t : targetChecks(s)) {
    if (!t.ok) return false;
  }
  return true;
}

std::string evaluationJsonLines(const std::vector<ViewEvaluation>& rs) {
  std::ostringstream o;
  for (const auto& r : rs) {
    Json j;
    j["capture"] = r.capture;
    j["view"] = r.view;
    j["role"] = toString(r.role);
    j["frame"] = r.frame;
    j["realism"] = r.realism;
    j["segment_status"] = toString(r.segmentStatus);
    j["feature_status"] = toString(r.featureStatus);
    j["reason"] = r.reason;
    if (r.hasTruth) {
      j["iou"] = r.iou;
      j["boundary_mean_px"] = r.boundary.mean;
      j["boundary_max_px"] = r.boundary.max;
      Json lm = Json::object();
      for (int k = 0; k < kLandmarkCount; ++k) {
        if (!r.evaluated[static_cast<size_t>(k)]) continue;
        lm[toString(static_cast<Landmark>(k))] = {
            {"error_px", r.errorPx[static_cast<size_t>(k)]},
            {"estimated", r.estimated[static_cast<size_t>(k)]}};
      }
      if (r.hasLandmarks) j["landmarks"] = lm;
      if (r.hasParts) {
        j["part_accuracy"] = r.partAccuracy;
        j["part_pixels"] = r.partPixels;
      }
    }
    o << j.dump() << "\n";
  }
  return o.str();
}

}  // namespace modelcap
