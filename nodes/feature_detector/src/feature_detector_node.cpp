#include "modelcap/feature_detector/feature_detector_node.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/camera/png.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"

namespace modelcap {
namespace {

// The library's flag bits are the message's.
static_assert(uint32_t{kFeatureNoArmpitGap} == uint32_t{msgs::BodyFeatures::FLAG_NO_ARMPIT_GAP});
static_assert(uint32_t{kFeatureNoCrotchGap} == uint32_t{msgs::BodyFeatures::FLAG_NO_CROTCH_GAP});
static_assert(uint32_t{kFeatureCutByBorder} == uint32_t{msgs::BodyFeatures::FLAG_CUT_BY_BORDER});
static_assert(uint32_t{kFeatureSeveralBlobs} == uint32_t{msgs::BodyFeatures::FLAG_SEVERAL_BLOBS});
static_assert(uint32_t{kFeatureNoReference} == uint32_t{msgs::BodyFeatures::FLAG_NO_REFERENCE});
static_assert(uint32_t{kFeatureImplausibleShape} ==
              uint32_t{msgs::BodyFeatures::FLAG_IMPLAUSIBLE_SHAPE});
static_assert(uint32_t{kFeatureObliqueView} == uint32_t{msgs::BodyFeatures::FLAG_OBLIQUE_VIEW});
static_assert(uint32_t{kFeatureKeyColouredClothes} ==
              uint32_t{msgs::BodyFeatures::FLAG_KEY_COLOURED_CLOTHES});
static_assert(uint32_t{kFeatureStride} == uint32_t{msgs::BodyFeatures::FLAG_STRIDE});
static_assert(uint32_t{kFeatureInPieces} == uint32_t{msgs::BodyFeatures::FLAG_IN_PIECES});
static_assert(static_cast<int>(BodyPart::kRightLeg) == msgs::BodyFeatures::PART_RIGHT_LEG);

constexpr size_t kDoneMemory = 64;  // detected sets remembered to spot late silhouettes

std::string setName(uint64_t seq, int64_t stampNs) {
  return str("frame set seq ", seq, " (stamp ", stampNs, " ns)");
}

// Joins sentences: "ok" is dropped as soon as there is anything else to say.
std::string addSentence(const std::string& reason, const std::string& sentence) {
  if (sentence.empty()) return reason;
  if (reason.empty() || reason == "ok") return sentence;
  return reason + " " + sentence;
}

// A view whose silhouette could not be used: no features, a status and a reason.
ViewFeatures failedView(const std::string& view, ViewRole role, FeatureStatus status,
                        const std::string& reason) {
  ViewFeatures f;
  f.view = view;
  f.role = role;
  f.status = status;
  f.reason = reason;
  f.reported = landmarksOf(role);
  return f;
}

// Checks that every chain point lies inside the image, then on the mask; the first one that
// does not is named.
Status checkChain(const std::vector<cv::Point>& chain, const cv::Mat& mask) {
  for (size_t i = 0; i < chain.size(); ++i) {
    const cv::Point& p = chain[i];
    if (p.x < 0 || p.y < 0 || p.x >= mask.cols || p.y >= mask.rows) {
      return dataLoss(str("border chain point ", i, " (", p.x, ", ", p.y, ") is outside the ",
                          mask.cols, "x", mask.rows, " mask"));
    }
  }
  for (size_t i = 0; i < chain.size(); ++i) {
    const cv::Point& p = chain[i];
    if (mask.at<uint8_t>(p) == 0) {
      return dataLoss(str("border chain point ", i, " (", p.x, ", ", p.y,
                          ") is not on the mask: chain and mask do not belong together"));
    }
  }
  return Status::ok();
}

}  // namespace

Status FeatureDetectorNodeOptions::validate() const {
  if (views.empty()) return invalidArgument("feature-detector: 'views' names no view");
  for (const auto& v : views) {
    if (v.empty() || v.find('/') != std::string::npos || v.find(' ') != std::string::npos) {
      return invalidArgument(str("feature-detector: bad view name '", v, "' in 'views'"));
    }
  }
  if (std::set<std::string>(views.begin(), views.end()).size() != views.size()) {
    return invalidArgument("feature-detector: a view is listed twice in 'views'");
  }
  for (const auto& [v, role] : roles) {
    if (std::find(views.begin(), views.end(), v) == views.end()) {
      return invalidArgument(str("feature-detector: 'roles' names view '", v,
                                 "', which is not in 'views' (", join(views, ","), ")"));
    }
  }
  if (pendingSets < 1) {
    return invalidArgument("feature-detector: pending_sets must be at least 1");
  }
  if (pngCompression < 0 || pngCompression > 9) {
    return invalidArgument("feature-detector: png_compression must be 0..9");
  }
  Status s = features.validate();
  if (!s.isOk()) return invalidArgument(str("feature-detector: ", s.message()));
  return Status::ok();
}

Result<std::map<std::string, ViewRole>> parseViewRoles(const std::string& text) {
  std::map<std::string, ViewRole> roles;
  for (const auto& item : split(text, ',')) {
    const std::string entry = trim(item);
    if (entry.empty()) continue;
    const size_t colon = entry.find(':');
    if (colon == std::string::npos) {
      return invalidArgument(
          str("roles: '", entry, "' is not VIEW:ROLE (e.g. roles=front:front,cam1:left)"));
    }
    const std::string view = trim(entry.substr(0, colon));
    auto role = parseViewRole(trim(entry.substr(colon + 1)));
    if (!role) return invalidArgument(str("roles: view '", view, "': ", role.status().message()));
    if (view.empty()) return invalidArgument(str("roles: '", entry, "' names no view"));
    if (roles.count(view)) return invalidArgument(str("roles: view '", view, "' given twice"));
    roles[view] = *role;
  }
  return roles;
}

Result<FeatureDetectorNodeOptions> declareFeatureDetectorParams(ParamSet& p) {
  FeatureDetectorNodeOptions o;
  FeatureOptions& f = o.features;
  const std::vector<std::string> views =
      p.declare("views", std::vector<std::string>{"front", "left", "back", "right"},
                "view names: front,left or [front, left]");
  const std::string roles =
      join(p.declare("roles", std::vector<std::string>{},
                     "VIEW:ROLE,... or [VIEW:ROLE, ...] (front|back|left|right); unset views: "
                     "from the calibration"),
           ",");
  f.footBand = p.declare("foot_band", f.footBand, "bottom band of the feet, fraction of height");
  f.headBand = p.declare("head_band", f.headBand, "head top search band, fraction of height");
  f.minArmGap = p.declare("min_arm_gap", f.minArmGap, "shallowest armpit gap, fraction of height");
  f.minCrotchGap =
      p.declare("min_crotch_gap", f.minCrotchGap, "shallowest leg gap, fraction of height");
  f.hemRatio = p.declare("hem_ratio", f.hemRatio, "gap width ratio above which a gap is a hem");
  f.armpitFraction = p.declare("armpit_fraction", f.armpitFraction,
                               "estimated armpit height below the head top, fraction of height");
  f.crotchFraction = p.declare("crotch_fraction", f.crotchFraction,
                               "estimated crotch height below the head top, fraction of height");
  f.neckFraction = p.declare("neck_fraction", f.neckFraction,
                             "estimated neck height below the head top, fraction of height");
  f.estimatedConfidence = p.declare("estimated_confidence", f.estimatedConfidence,
                                    "confidence of a point estimated from proportions");
  o.pendingSets = p.declare("pending_sets", o.pendingSets,
                            "incomplete frame sets held; older ones are detected as they are");
  o.pngCompression = p.declare("png_compression", o.pngCompression, "labels PNG level 0..9");
  o.bestEffort = p.declare("best_effort", false, "best-effort QoS (live cameras)");
  o.useImages = p.declare("use_images", o.useImages,
                          "also take camera/<view>/image: side views find the near arm's outline "
                          "in it (a set waits for its side views' images); false when no images "
                          "come");
  f.armEdgeSearch = p.declare("arm_edge_search", f.armEdgeSearch,
                              "side views: pixels the near arm's edges may move onto the image's "
                              "outline (0: off)");

  o.views = views;
  auto r = parseViewRoles(roles);
  if (!r) return invalidArgument(str("feature-detector: ", r.status().message()));
  o.roles = std::move(*r);
  return o;
}

msgs::BodyFeatures::Status toProto(FeatureStatus s) {
  switch (s) {
    case FeatureStatus::kOk:
      return msgs::BodyFeatures::STATUS_OK;
    case FeatureStatus::kPartial:
      return msgs::BodyFeatures::STATUS_PARTIAL;
    case FeatureStatus::kNoPerson:
      return msgs::BodyFeatures::STATUS_NO_PERSON;
    case FeatureStatus::kBadInput:
      return msgs::BodyFeatures::STATUS_BAD_INPUT;
  }
  return msgs::BodyFeatures::STATUS_UNSPECIFIED;
}

void toBodyFeaturesMessage(const ViewFeatures& f, const msgs::Header& header, int width, int height,
                           int chainLength, int pngCompression, msgs::BodyFeatures* msg) {
  msg->Clear();
  *msg->mutable_header() = header;
  msg->set_width(static_cast<uint32_t>(std::max(0, width)));
  msg->set_height(static_cast<uint32_t>(std::max(0, height)));
  msg->set_view_role(toString(f.role));
  msg->set_status(toProto(f.status));
  msg->set_flags(f.flags);
  msg->set_reason(f.reason.empty() ? std::string(toString(f.status)) : f.reason);
  const bool detected = f.status == FeatureStatus::kOk || f.status == FeatureStatus::kPartial;
  if (!detected) return;
  for (Landmark l : f.reported) {
    const FeaturePoint& p = f.point(l);
    auto* m = msg->add_features();
    m->set_name(toString(l));
    m->set_x(p.pixel.x);
    m->set_y(p.pixel.y);
    m->set_confidence(static_cast<float>(p.confidence));
    m->set_found(p.found);
    m->set_chain_index(p.chainIndex);
  }
  msg->set_head_top_y(f.limits.headTopY);
  msg->set_neck_y(f.limits.neckY);
  msg->set_armpit_y(f.limits.armpitY);
  msg->set_crotch_y(f.limits.crotchY);
  msg->set_sole_y(f.limits.soleY);
  if (!f.labels.empty()) {
    if (auto png = encodeMapPng(f.labels, pngCompression)) msg->set_labels_png(std::move(*png));
  }
  for (const ChainSpan& s : f.spans) {
    auto* m = msg->add_spans();
    m->set_part(static_cast<msgs::BodyFeatures::Part>(s.part));
    m->set_begin(static_cast<uint32_t>(std::max(0, s.begin)));
    m->set_end(static_cast<uint32_t>(std::max(0, s.end)));
  }
  msg->set_chain_length(static_cast<uint32_t>(std::max(0, chainLength)));
  for (int a : f.partArea) msg->add_part_area(static_cast<uint32_t>(std::max(0, a)));
}

Result<cv::Mat> decodeBodyFeaturesLabels(const msgs::BodyFeatures& msg) {
  if (msg.labels_png().empty()) return cv::Mat();
  const std::string& d = msg.labels_png();
  cv::Mat buf(1, static_cast<int>(d.size()), CV_8U, const_cast<char*>(d.data()));
  cv::Mat m = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
  if (m.empty() || m.type() != CV_8U || m.cols != static_cast<int>(msg.width()) ||
      m.rows != static_cast<int>(msg.height())) {
    return dataLoss("features: labels_png does not decode to an 8-bit width x height image");
  }
  return m;
}

Result<ViewFeatures> fromBodyFeaturesMessage(const msgs::BodyFeatures& msg) {
  ViewFeatures f;
  f.view = msg.header().frame_id();
  auto role = parseViewRole(msg.view_role());
  if (!role) return invalidArgument(str("features: ", role.status().message()));
  f.role = *role;
  switch (msg.status()) {
    case msgs::BodyFeatures::STATUS_OK:
      f.status = FeatureStatus::kOk;
      break;
    case msgs::BodyFeatures::STATUS_PARTIAL:
      f.status = FeatureStatus::kPartial;
      break;
    case msgs::BodyFeatures::STATUS_NO_PERSON:
      f.status = FeatureStatus::kNoPerson;
      break;
    default:
      f.status = FeatureStatus::kBadInput;
      break;
  }
  f.flags = msg.flags();
  f.reason = msg.reason();
  for (const auto& m : msg.features()) {
    auto l = parseLandmark(m.name());
    if (!l) return invalidArgument(str("features: unknown landmark '", m.name(), "'"));
    FeaturePoint& p = f.point(*l);
    p.pixel = {m.x(), m.y()};
    p.confidence = m.confidence();
    p.found = m.found();
    p.chainIndex = m.chain_index();
    f.reported.push_back(*l);
  }
  f.limits = {msg.head_top_y(), msg.neck_y(), msg.armpit_y(), msg.crotch_y(), msg.sole_y()};
  for (double v :
       {f.limits.headTopY, f.limits.neckY, f.limits.armpitY, f.limits.crotchY, f.limits.soleY}) {
    if (!std::isfinite(v)) return invalidArgument("features: a part limit is not a finite row");
  }
  for (const auto& m : msg.features()) {
    if (!std::isfinite(m.x()) || !std::isfinite(m.y())) {
      return invalidArgument(str("features: landmark '", m.name(), "' is not at a finite pixel"));
    }
  }
  // The message does not carry the body's column (the centre of the head's top rows); the head
  // top's column is the nearest it tells.
  f.bodyColumn = f.point(Landmark::kHeadTop).pixel.x;
  auto labels = decodeBodyFeaturesLabels(msg);
  if (!labels) return labels.status();
  f.labels = std::move(*labels);
  for (const auto& m : msg.spans()) {
    if (m.part() < 0 || m.part() >= kBodyPartCount) {
      return invalidArgument(str("features: span of unknown part ", m.part()));
    }
    f.spans.push_back(
        {static_cast<BodyPart>(m.part()), static_cast<int>(m.begin()), static_cast<int>(m.end())});
  }
  for (int i = 0; i < std::min(kBodyPartCount, msg.part_area_size()); ++i) {
    f.partArea[static_cast<size_t>(i)] = static_cast<int>(msg.part_area(i));
  }
  return f;
}

cv::Mat drawFeatureOverlay(const cv::Mat& bgr, const msgs::Silhouette& silhouette,
                           const msgs::BodyFeatures& features, cv::Rect crop) {
  const int w = static_cast<int>(features.width()), h = static_cast<int>(features.height());
  cv::Mat img(std::max(h, 1), std::max(w, 1), CV_8UC3, cv::Scalar(0, 0, 0));
  if (!bgr.empty() && bgr.cols == img.cols && bgr.rows == img.rows) {
    if (bgr.type() == CV_8UC3) {
      bgr.copyTo(img);
    } else if (bgr.type() == CV_8UC1) {
      cv::cvtColor(bgr, img, cv::COLOR_GRAY2BGR);
    }
  }
  auto parsed = fromBodyFeaturesMessage(features);
  std::vector<cv::Point> chain;
  if (auto c = decodeSilhouetteChain(silhouette)) chain = std::move(*c);
  if (parsed && !parsed->labels.empty() && parsed->labels.size() == img.size()) {
    for (int y = 0; y < img.rows; ++y) {
      const uint8_t* l = parsed->labels.ptr<uint8_t>(y);
      cv::Vec3b* p = img.ptr<cv::Vec3b>(y);
      for (int x = 0; x < img.cols; ++x) {
        if (l[x] == 0 || l[x] >= kBodyPartCount) continue;
        const cv::Vec3b c = partColour(static_cast<BodyPart>(l[x]));
        for (int k = 0; k < 3; ++k) p[x][k] = static_cast<uint8_t>((p[x][k] * 11 + c[k] * 9) / 20);
      }
    }
  }
  if (parsed && !parsed->spans.empty()) {
    drawFeatures(*parsed, chain, &img);
  } else {
    for (const cv::Point& p : chain) {
      if (p.x >= 0 && p.y >= 0 && p.x < img.cols && p.y < img.rows) {
        img.at<cv::Vec3b>(p) = {200, 200, 200};
      }
    }
  }

  crop &= cv::Rect(0, 0, img.cols, img.rows);
  if (!crop.empty()) img = img(crop).clone();

  // Caption under the picture: view, role, status, flags, then the reason wrapped.
  std::vector<std::string> lines;
  std::string head =
      str(features.header().frame_id(), " (", features.view_role(), ") seq ",
          features.header().seq(), ": ", msgs::BodyFeatures::Status_Name(features.status()));
  for (int bit = 0; bit < 6; ++bit) {
    const uint32_t f = 1u << bit;
    if (features.flags() & f) {
      head += " " + msgs::BodyFeatures::Flag_Name(static_cast<msgs::BodyFeatures::Flag>(f));
    }
  }
  const size_t perLine = static_cast<size_t>(std::max(20, img.cols / 8));
  auto wrap = [&](const std::string& text) {
    std::string line;
    for (const auto& word : split(text, ' ')) {
      if (!line.empty() && line.size() + 1 + word.size() > perLine) {
        lines.push_back(line);
        line.clear();
      }
      line += (line.empty() ? "" : " ") + word;
    }
    if (!line.empty()) lines.push_back(line);
  };
  wrap(head);
  const size_t headLines = lines.size();
  if (!parsed) wrap(str("(", parsed.status().message(), ")"));
  wrap(features.reason());
  constexpr int kLineHeight = 16;
  cv::Mat out(img.rows + kLineHeight * static_cast<int>(lines.size()) + 6, img.cols, CV_8UC3,
              cv::Scalar(32, 32, 32));
  img.copyTo(out(cv::Rect(0, 0, img.cols, img.rows)));
  for (size_t i = 0; i < lines.size(); ++i) {
    cv::putText(out, lines[i], {4, img.rows + kLineHeight * static_cast<int>(i + 1)},
                cv::FONT_HERSHEY_SIMPLEX, 0.4,
                i < headLines ? cv::Scalar(255, 255, 255) : cv::Scalar(200, 200, 200), 1,
                cv::LINE_AA);
  }
  return out;
}

Result<FeatureDetectorLogic> FeatureDetectorLogic::create(
    const FeatureDetectorNodeOptions& options) {
  MC_RETURN_IF_ERROR(options.validate());
  FeatureDetectorLogic logic;
  logic.options_ = options;
  logic.detector_ = FeatureDetector(options.features);
  for (size_t i = 0; i < options.views.size(); ++i) logic.viewIndex_[options.views[i]] = i;
  logic.cameras_.resize(options.views.size());
  logic.images_.resize(options.views.size());
  logic.newestImage_.assign(options.views.size(), -1);
  logic.evictedImage_.assign(options.views.size(), -1);
  // Before any calibration the role is the one set by hand or the view's name, if any.
  for (const std::string& v : options.views) {
    const auto role = logic.roleOf(v);
    logic.imageSubscribed_.push_back(options.useImages && (!role || isSideRole(*role)));
  }
  return logic;
}

std::optional<ViewRole> FeatureDetectorLogic::roleOf(const std::string& view,
                                                     std::string* source) const {
  if (auto it = options_.roles.find(view); it != options_.roles.end()) {
    if (source) *source = "set";
    return it->second;
  }
  if (auto it = viewIndex_.find(view); it != viewIndex_.end() && cameras_[it->second].camera) {
    if (source) *source = "calibration";
    return viewRoleOf(*cameras_[it->second].camera);
  }
  if (auto r = parseViewRole(view)) {
    if (source) *source = "name";
    return *r;
  }
  return std::nullopt;
}

std::vector<FeatureDetectorLogic::Output> FeatureDetectorLogic::onCalibration(
    const std::string& view, const msgs::CameraCalibration& calibration) {
  std::vector<Output> out;
  auto it = viewIndex_.find(view);
  if (it == viewIndex_.end()) return out;
  CameraState& c = cameras_[it->second];
  auto camera = fromCalibrationMsg(calibration);
  if (!camera) {
    c.camera.reset();
    c.error = camera.status().message();
  } else {
    c.camera = std::move(*camera);
    c.error.clear();
  }
  // The view's role may have changed, and with it what its pending sets wait for.
  detectComplete(&out);
  return out;
}

void FeatureDetectorLogic::rememberDone(const SetKey& key) {
  done_.push_back(key);
  while (done_.size() > kDoneMemory) done_.pop_front();
}

bool FeatureDetectorLogic::isDone(const SetKey& key) const {
  return std::find(done_.begin(), done_.end(), key) != done_.end();
}

FeatureDetectorLogic::PendingSet* FeatureDetectorLogic::findPending(const SetKey& key) {
  auto it = std::find_if(pending_.begin(), pending_.end(),
                         [&](const PendingSet& s) { return s.key == key; });
  return it == pending_.end() ? nullptr : &*it;
}

bool FeatureDetectorLogic::usesImage(size_t index) const {
  if (!imageSubscribed_[index]) return false;
  const auto role = roleOf(options_.views[index]);
  return role && isSideRole(*role);
}

bool FeatureDetectorLogic::subscribesImage(const std::string& view) const {
  auto it = viewIndex_.find(view);
  return it != viewIndex_.end() && imageSubscribed_[it->second];
}

const msgs::Image* FeatureDetectorLogic::imageFor(size_t index, const SetKey& key) const {
  for (const auto& [k, image] : images_[index]) {
    if (k == key) return &image;
  }
  return nullptr;
}

std::string FeatureDetectorLogic::Missing::text() const {
  std::vector<std::string> parts;
  if (!silhouettes.empty()) parts.push_back("no silhouette from " + join(silhouettes, ", "));
  if (!images.empty()) parts.push_back("no image from " + join(images, ", "));
  return join(parts, "; ");
}

FeatureDetectorLogic::Missing FeatureDetectorLogic::missing(const PendingSet& set) const {
  Missing m;
  for (size_t i = 0; i < options_.views.size(); ++i) {
    auto sil = set.byView.find(i);
    if (sil == set.byView.end()) {
      m.silhouettes.push_back(options_.views[i]);
      continue;
    }
    // An image is waited for while it can still come: no newer image of the view came yet.
    if (!usesImage(i) || sil->second.status() != msgs::Silhouette::STATUS_OK ||
        imageFor(i, set.key)) {
      continue;
    }
    if (newestImage_[i] <= static_cast<int64_t>(set.key.seq)) m.images.push_back(options_.views[i]);
  }
  return m;
}

std::string FeatureDetectorLogic::incompleteNote(const PendingSet& set, const std::string& when,
                                                 bool advise) const {
  const Missing m = missing(set);
  if (m.empty()) return "";
  return str("Its ", setName(set.key.seq, set.key.stampNs), " was incomplete (", m.text(), ") ",
             when,
             advise && !m.images.empty() ? " (or set use_images=false when no images come)." : ".");
}

FeatureDetectorLogic::PendingSet& FeatureDetectorLogic::startSet(const SetKey& key,
                                                                 std::vector<Output>* out) {
  ++started_;
  // The sets that have waited for pending_sets newer ones are detected as they are.
  while (!pending_.empty() &&
         started_ - pending_.front().started >= static_cast<uint64_t>(options_.pendingSets)) {
    PendingSet old = std::move(pending_.front());
    pending_.pop_front();
    finishSet(old,
              incompleteNote(old,
                             str("when ", options_.pendingSets,
                                 " newer sets had started, so it was detected with what "
                                 "came; check the segmenter and camera of those views"),
                             /*advise=*/true),
              out);
  }
  pending_.push_back(PendingSet{key, started_, {}});
  return pending_.back();
}

void FeatureDetectorLogic::finishSet(const PendingSet& set, const std::string& note,
                                     std::vector<Output>* out) {
  rememberDone(set.key);
  for (auto& o : detectSet(set.key, set.byView, note)) out->push_back(std::move(o));
}

void FeatureDetectorLogic::detectComplete(std::vector<Output>* out) {
  for (size_t k = 0; k < pending_.size();) {
    if (!missing(pending_[k]).empty()) {
      ++k;
      continue;
    }
    PendingSet complete = std::move(pending_[k]);
    pending_.erase(pending_.begin() + static_cast<std::ptrdiff_t>(k));
    finishSet(complete, "", out);
  }
}

std::vector<FeatureDetectorLogic::Output> FeatureDetectorLogic::onSilhouette(
    const std::string& view, const msgs::Silhouette& silhouette) {
  std::vector<Output> out;
  auto vit = viewIndex_.find(view);
  if (vit == viewIndex_.end()) return out;  // not subscribed: nowhere to publish
  const size_t index = vit->second;
  const SetKey key{silhouette.header().seq(), silhouette.header().stamp_ns()};
  const std::string name = setName(key.seq, key.stampNs);
  auto alone = [&](const std::string& why) {
    for (auto& o : detectSet(key, {{index, silhouette}}, why)) out.push_back(std::move(o));
  };
  if (isDone(key)) {
    alone(str("This silhouette came after its ", name,
              " was detected, so it was detected without the other views."));
    return out;
  }
  PendingSet* set = findPending(key);
  if (set && set->byView.count(index)) {
    alone(str("A second silhouette of ", view, " for ", name,
              " was detected on its own; check that the camera's seq numbers are unique."));
    return out;
  }
  if (!set) set = &startSet(key, &out);
  set->byView.emplace(index, silhouette);
  detectComplete(&out);
  return out;
}

std::vector<FeatureDetectorLogic::Output> FeatureDetectorLogic::onImage(const std::string& view,
                                                                        const msgs::Image& image) {
  std::vector<Output> out;
  auto vit = viewIndex_.find(view);
  // Kept whatever the view's role is now (a calibration may make it a side view).
  if (vit == viewIndex_.end() || !imageSubscribed_[vit->second]) return out;
  const size_t index = vit->second;
  const SetKey key{image.header().seq(), image.header().stamp_ns()};
  // Even a late image shows that older ones are not coming.
  newestImage_[index] = std::max(newestImage_[index], static_cast<int64_t>(key.seq));
  if (isDone(key) || imageFor(index, key)) return out;  // late, or a second one: dropped
  auto& buffer = images_[index];
  buffer.emplace_back(key, image);
  while (buffer.size() > imageBufferSize()) {
    evictedImage_[index] =
        std::max(evictedImage_[index], static_cast<int64_t>(buffer.front().first.seq));
    buffer.pop_front();
  }
  // This image completes its own set, or (being newer) sets that waited for a lost one.
  detectComplete(&out);
  return out;
}

std::vector<FeatureDetectorLogic::Output> FeatureDetectorLogic::flush() {
  std::vector<Output> out;
  while (!pending_.empty()) {
    PendingSet old = std::move(pending_.front());
    pending_.pop_front();
    finishSet(old, incompleteNote(old, "at the end of the stream", false), &out);
  }
  return out;
}

std::vector<FeatureDetectorLogic::Output> FeatureDetectorLogic::detectSet(
    const SetKey& key, const std::map<size_t, msgs::Silhouette>& byView, const std::string& note) {
  // Per view: the result (filled directly when the silhouette is unusable) or an input for
  // the detector.
  struct Item {
    size_t index = 0;
    const msgs::Silhouette* msg = nullptr;
    msgs::Header header;
    int chainLength = 0;
    std::string notes;                 // this view's own remarks, appended to its reason
    std::optional<ViewFeatures> done;  // set: not given to the detector
    int input = -1;                    // index into `inputs`
  };
  std::vector<Item> items;
  std::vector<ViewSilhouette> inputs;
  items.reserve(byView.size());
  inputs.reserve(byView.size());
  for (const auto& [index, sil] : byView) {
    Item item;
    item.index = index;
    item.msg = &sil;
    const std::string& view = options_.views[index];
    item.header = sil.header();
    if (item.header.frame_id().empty()) item.header.set_frame_id(view);

    std::string roleSource;
    const std::optional<ViewRole> role = roleOf(view, &roleSource);
    const CameraState& cam = cameras_[index];
    const ViewRole shownRole = role.value_or(ViewRole::kFront);
    if (!cam.error.empty()) {
      item.notes = addSentence(item.notes, str("The calibration of ", view, " is unusable (",
                                               cam.error, "); its views are not aligned."));
    }
    if (!role) {
      item.done = failedView(
          view, shownRole, FeatureStatus::kBadInput,
          str("bad input: view '", view, "' has no role: no calibration arrived on camera/", view,
              "/calibration and the name is not front, back, left or right; publish the "
              "calibration or set roles=",
              view, ":front (or back, left, right)."));
      items.push_back(std::move(item));
      continue;
    }
    if (roleSource == "name" && cam.error.empty()) {
      item.notes = addSentence(item.notes, str("No calibration of ", view, " (camera/", view,
                                               "/calibration): role taken from the view name, "
                                               "views not aligned."));
    }
    // An oblique camera (far from every orthogonal role) is reported by the detector itself.

    const msgs::Silhouette::Status st = sil.status();
    const std::string why = sil.reason().empty() ? "no reason given" : sil.reason();
    if (st == msgs::Silhouette::STATUS_NO_PERSON) {
      item.done = failedView(view, *role, FeatureStatus::kNoPerson,
                             str("no person: the segmenter found no one (", why,
                                 "); check that the person is in the picture."));
      items.push_back(std::move(item));
      continue;
    }
    if (st != msgs::Silhouette::STATUS_OK) {
      item.done =
          failedView(view, *role, FeatureStatus::kBadInput,
                     st == msgs::Silhouette::STATUS_BAD_KEY
                         ? str("bad input: the segmenter found no background key (", why, ").")
                         : str("bad input: the segmenter could not read the image (", why, ")."));
      items.push_back(std::move(item));
      continue;
    }
    if (sil.mask_png().empty() || sil.chain_code().empty()) {
      item.done =
          failedView(view, *role, FeatureStatus::kBadInput,
                     str("bad input: the silhouette says a person was found but carries no ",
                         sil.mask_png().empty() ? "mask (mask_png)" : "border chain (chain_code)",
                         "; is the publisher a modelcap segmenter?"));
      items.push_back(std::move(item));
      continue;
    }
    auto mask = decodeSilhouetteMask(sil);
    if (!mask) {
      item.done = failedView(view, *role, FeatureStatus::kBadInput,
                             str("bad input: ", mask.status().message(), "."));
      items.push_back(std::move(item));
      continue;
    }
    auto chain = decodeSilhouetteChain(sil);
    if (!chain) {
      item.done = failedView(view, *role, FeatureStatus::kBadInput,
                             str("bad input: ", chain.status().message(), "."));
      items.push_back(std::move(item));
      continue;
    }
    if (Status s = checkChain(*chain, *mask); !s.isOk()) {
      item.done = failedView(view, *role, FeatureStatus::kBadInput,
                             str("bad input: silhouette ", s.message(), "."));
      items.push_back(std::move(item));
      continue;
    }
    ViewSilhouette in;
    in.view = view;
    in.role = *role;
    if (cam.camera) {
      if (cam.camera->width == mask->cols && cam.camera->height == mask->rows) {
        in.camera = &*cam.camera;
      } else {
        item.notes = addSentence(
            item.notes, str("The calibration of ", view, " is for ", cam.camera->width, "x",
                            cam.camera->height, " images but the silhouette is ", mask->cols, "x",
                            mask->rows, ": calibration ignored, views not aligned."));
      }
    }
    in.mask = std::move(*mask);
    in.chain = std::move(*chain);
    in.hasPerson = true;
    in.segmenterReason = sil.reason();
    in.touchesBorder = (sil.flags() & msgs::Silhouette::FLAG_TOUCHES_BORDER) != 0;
    in.severalBlobs = (sil.flags() & msgs::Silhouette::FLAG_SEVERAL_BLOBS) != 0;
    in.keyColouredClothes = (sil.flags() & (msgs::Silhouette::FLAG_JOINED_PIECES |
                                            msgs::Silhouette::FLAG_KEY_LIKE_CLOTHES)) != 0;
    in.cameApart = (sil.flags() & msgs::Silhouette::FLAG_CAME_APART) != 0;
    // Only side views use the colour image (the near arm's outline on the torso).
    if (usesImage(index)) {
      const msgs::Image* image = imageFor(index, key);
      auto bgr = image ? decodeImage(*image) : Result<cv::Mat>(notFound("no image"));
      if (bgr) {
        in.image = std::move(*bgr);  // the detector checks that it fits the mask
      } else if (image) {
        item.notes = addSentence(
            item.notes, str("The image of ", view, " cannot be read (", bgr.status().message(),
                            "), so its near arm is placed from the front "
                            "view alone."));
      } else if (evictedImage_[index] >= static_cast<int64_t>(key.seq)) {
        item.notes = addSentence(
            item.notes,
            str("The image of ", view,
                " for this set was dropped from the buffer (the "
                "silhouettes are more than ",
                imageBufferSize(),
                " sets behind the images), so its near arm is placed from the front view "
                "alone; raise pending_sets or speed up the segmenter."));
      } else {
        item.notes = addSentence(
            item.notes, str("No image of ", view,
                            " came for this set, so its near arm is "
                            "placed from the front view alone (set use_images=false when no "
                            "images come)."));
      }
    } else if (options_.useImages && isSideRole(*role) && !imageSubscribed_[index]) {
      item.notes = addSentence(
          item.notes, str("View ", view,
                          " is named like a front or back view but its calibration makes it "
                          "a ",
                          toString(*role),
                          " view, so its images were not subscribed and its near "
                          "arm is placed from the front view alone; rename the view or set roles=",
                          view, ":", toString(*role), "."));
    }
    item.chainLength = static_cast<int>(in.chain.size());
    item.input = static_cast<int>(inputs.size());
    inputs.push_back(std::move(in));
    items.push_back(std::move(item));
  }

  std::vector<ViewFeatures> detected;
  if (!inputs.empty()) {
    try {
      detector_.detect(inputs, &detected);
    } catch (const cv::Exception& e) {
      detected.clear();
      for (const ViewSilhouette& in : inputs) {
        detected.push_back(
            failedView(in.view, in.role, FeatureStatus::kBadInput,
                       str("bad input: feature detection failed (", e.what(), ").")));
      }
    }
  }
  MC_CHECK(detected.size() == inputs.size(), "FeatureDetector::detect: one result per view");

  std::vector<Output> out;
  out.reserve(items.size());
  for (Item& item : items) {
    ViewFeatures f = item.done ? std::move(*item.done) : std::move(detected[item.input]);
    if (f.reason.empty()) f.reason = toString(f.status);
    int chainLength = item.chainLength;
    if (chainLength == 0 && !f.spans.empty()) chainLength = f.spans.back().end;
    f.reason = addSentence(addSentence(f.reason, item.notes), note);
    Output o;
    o.viewIndex = item.index;
    toBodyFeaturesMessage(f, item.header, static_cast<int>(item.msg->width()),
                          static_cast<int>(item.msg->height()), chainLength,
                          options_.pngCompression, &o.features);
    out.push_back(std::move(o));
  }
  return out;
}

int runFeatureDetectorNode(Node& node, const FeatureDetectorNodeOptions& options) {
  auto logic = FeatureDetectorLogic::create(options);
  if (!logic) {
    node.error(logic.status().message());
    return 1;
  }
  const QoS qos = options.bestEffort ? QoS::bestEffort(4) : QoS::reliable();
  std::vector<Publisher<msgs::BodyFeatures>> pubs;
  std::vector<Subscription> subs;
  pubs.reserve(options.views.size());
  for (const std::string& v : options.views) {
    auto pub = node.advertise<msgs::BodyFeatures>("features/" + v, qos);
    if (!pub) {
      node.error(pub.status().message());
      return 1;
    }
    pubs.push_back(std::move(*pub));
  }
  uint64_t silhouettes = 0, images = 0, published = 0, failed = 0;
  auto publish = [&](std::vector<FeatureDetectorLogic::Output> outputs) {
    for (auto& o : outputs) {
      const auto st = o.features.status();
      if (st != msgs::BodyFeatures::STATUS_OK) {
        if (++failed <= 10 || failed % 100 == 0) {
          node.warn(str(options.views[o.viewIndex], " #", o.features.header().seq(), ": ",
                        msgs::BodyFeatures::Status_Name(st), ": ", o.features.reason()));
        }
      }
      if (Status s = pubs[o.viewIndex].publish(o.features); !s.isOk()) {
        node.warn(s.message());
      } else {
        ++published;
      }
    }
  };
  // Keeps a subscription; false (the error logged) when it failed.
  auto keep = [&](Result<Subscription> sub) {
    if (!sub) {
      node.error(sub.status().message());
      return false;
    }
    subs.push_back(std::move(*sub));
    return true;
  };
  for (const std::string& v : options.views) {
    auto cal = node.subscribe<msgs::CameraCalibration>(
        "camera/" + v + "/calibration",
        [&, v](const msgs::CameraCalibration& c, const MessageInfo&) {
          publish(logic->onCalibration(v, c));
          std::string source;
          const auto role = logic->roleOf(v, &source);
          node.info(str("calibration of ", v, ": role ", role ? toString(*role) : "?", " (", source,
                        ")"));
        },
        QoS::latched(1));
    if (!keep(std::move(cal))) return 1;
    auto sub = node.subscribe<msgs::Silhouette>(
        "silhouette/" + v,
        [&, v](const msgs::Silhouette& s, const MessageInfo&) {
          ++silhouettes;
          publish(logic->onSilhouette(v, s));
        },
        qos);
    if (!keep(std::move(sub))) return 1;
    if (!logic->subscribesImage(v)) continue;
    auto img = node.subscribe<msgs::Image>(
        "camera/" + v + "/image",
        [&, v](const msgs::Image& im, const MessageInfo&) {
          ++images;
          publish(logic->onImage(v, im));
        },
        qos);
    if (!keep(std::move(img))) return 1;
  }
  node.info(str("detecting features in views ", join(options.views, ","), " (sets of ",
                options.views.size(),
                options.useImages ? " silhouettes and images" : " silhouettes", ", up to ",
                options.pendingSets, " pending)"));
  const int rc = node.spin();
  node.info(str("received ", silhouettes, " silhouettes and ", images, " images, published ",
                published, " features (", failed, " not ok), ", logic->pendingSets(),
                " incomplete sets left"));
  return rc;
}

}  // namespace modelcap
