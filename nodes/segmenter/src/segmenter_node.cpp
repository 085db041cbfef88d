#include "modelcap/segmenter/segmenter_node.hpp"

#include <algorithm>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "modelcap/camera/png.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/segment/chain.hpp"

namespace modelcap {

// The library's flags travel as they are in Silhouette.flags.
static_assert(uint32_t{kFlagTouchesBorder} == uint32_t{msgs::Silhouette::FLAG_TOUCHES_BORDER});
static_assert(uint32_t{kFlagSeveralBlobs} == uint32_t{msgs::Silhouette::FLAG_SEVERAL_BLOBS});
static_assert(uint32_t{kFlagImplausibleArea} == uint32_t{msgs::Silhouette::FLAG_IMPLAUSIBLE_AREA});
static_assert(uint32_t{kFlagJoinedPieces} == uint32_t{msgs::Silhouette::FLAG_JOINED_PIECES});
static_assert(uint32_t{kFlagKeyLikeClothes} == uint32_t{msgs::Silhouette::FLAG_KEY_LIKE_CLOTHES});
static_assert(uint32_t{kFlagCameApart} == uint32_t{msgs::Silhouette::FLAG_CAME_APART});
static_assert(uint32_t{kFlagNoisy} == uint32_t{msgs::Silhouette::FLAG_NOISY});

namespace {

constexpr int64_t kMaxPixels = int64_t{1} << 27;  // 134 MP: anything larger is refused

std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
  for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) {
    s.replace(p, from.size(), to);
  }
  return s;
}

const char* keyModeName(const SegmenterOptions& o) {
  if (o.method == SegmentMethod::kPlateDifference) return "plate_difference";
  switch (o.keyMode) {
    case KeyMode::kAuto:
      return "auto";
    case KeyMode::kGiven:
      return "given";
    case KeyMode::kPlate:
      return "plate";
  }
  return "?";
}

msgs::Silhouette::Status toProto(SegmentStatus s) {
  switch (s) {
    case SegmentStatus::kOk:
      return msgs::Silhouette::STATUS_OK;
    case SegmentStatus::kNoPerson:
      return msgs::Silhouette::STATUS_NO_PERSON;
    case SegmentStatus::kBadInput:
      return msgs::Silhouette::STATUS_BAD_INPUT;
    case SegmentStatus::kBadKey:
      return msgs::Silhouette::STATUS_BAD_KEY;
  }
  return msgs::Silhouette::STATUS_UNSPECIFIED;
}

}  // namespace

Status SegmenterNodeOptions::validate() const {
  if (views.empty()) return invalidArgument("segmenter: 'views' names no view");
  for (const auto& v : views) {
    if (v.empty() || v.find('/') != std::string::npos || v.find(' ') != std::string::npos) {
      return invalidArgument(str("segmenter: bad view name '", v, "' in 'views'"));
    }
  }
  if (std::set<std::string>(views.begin(), views.end()).size() != views.size()) {
    return invalidArgument("segmenter: a view is listed twice in 'views'");
  }
  if (pngCompression < 0 || pngCompression > 9) {
    return invalidArgument("segmenter: png_compression must be 0..9");
  }
  const bool needPlate =
      segmenter.method == SegmentMethod::kPlateDifference || segmenter.keyMode == KeyMode::kPlate;
  if (needPlate && platePath.empty()) {
    return invalidArgument(
        "segmenter: key_mode 'plate' / method 'plate_difference' need 'plate' (a path with "
        "{view})");
  }
  return segmenter.validate();
}

Result<SegmenterNodeOptions> declareSegmenterParams(ParamSet& p) {
  SegmenterNodeOptions o;
  SegmenterOptions& s = o.segmenter;
  const std::vector<std::string> views =
      p.declare("views", std::vector<std::string>{"front", "left", "back", "right"},
                "view names: front,left or [front, left]");
  const std::string method =
      p.declare("method", std::string("chroma_key"), "chroma_key | plate_difference");
  const std::string keyMode = p.declare(
      "key_mode", std::string("auto"),
      "auto (from the image border each frame) | given (key_bgr) | plate (from the plate)");
  const std::vector<double> key =
      p.declare("key_bgr", std::vector<double>{190, 80, 30}, "key colour B,G,R (key_mode given)");
  s.strongThreshold = p.declare("strong_threshold", s.strongThreshold,
                                "chroma distance from the key (0 key, 1 grey) of certain subject");
  s.weakThreshold =
      p.declare("weak_threshold", s.weakThreshold, "chroma distance grown from the seeds");
  s.weakNoiseFactor = p.declare("weak_noise_factor", s.weakNoiseFactor,
                                "key_mode auto, a person in pieces: second try with the weak "
                                "threshold at this x the 99th percentile of the border strip's "
                                "chroma distance (0 = no second try)");
  s.minWeakThreshold = p.declare("min_weak_threshold", s.minWeakThreshold,
                                 "lowest weak threshold of that second try");
  s.smoothAboveNoise = p.declare("smooth_above_noise", s.smoothAboveNoise,
                                 "key_mode auto: classify a 3x3 mean of the image when the "
                                 "border strip's 99th-percentile chroma distance exceeds this "
                                 "(a noisy screen; 0 = never)");
  s.noisyAboveNoise = p.declare("noisy_above_noise", s.noisyAboveNoise,
                                "key_mode auto: above this strip noise the image is very noisy "
                                "(FLAG_NOISY raised; 0 = never)");
  s.noisyKeyMeanPx = static_cast<int>(
      p.declare("noisy_key_mean_px", int64_t{s.noisyKeyMeanPx},
                "key_mode auto: when no key colour stands out, look for it on a mean of this "
                "many pixels square (odd; 0 = no second look)"));
  s.keyLikeThreshold = p.declare("key_like_threshold", s.keyLikeThreshold,
                                 "below: looks like the key (hole test, alpha 0)");
  s.darkBias = p.declare("dark_bias", s.darkBias, "grey levels added before chromaticity");
  s.darkRetryBias = p.declare("dark_retry_bias", s.darkRetryBias,
                              "key_mode auto, a person still in pieces: a try with this dark "
                              "bias (clothes of the key's hue, darker: navy on blue; 0 = none)");
  s.floorFraction = p.declare("floor_fraction", s.floorFraction,
                              "bottom of the person (feet, contact shadows) the dark try and the "
                              "notch filling leave alone, of its height; 0 = none");
  s.notchRadiusFraction = p.declare("notch_radius_fraction", s.notchRadiusFraction,
                                    "closing that finds dark notches of the key's hue in the rim, "
                                    "of the person's height; 0 = off");
  s.notchDarkness = p.declare("notch_darkness", s.notchDarkness,
                              "a notch pixel is taken in below this x the backdrop's brightness");
  s.morphRadiusPx = p.declare("morph_radius_px", s.morphRadiusPx, "opening radius, 0 = none");
  s.morphClose = p.declare("morph_close", s.morphClose, "also close (fills gaps <= 2r px)");
  s.minPersonAreaPx =
      p.declare("min_person_area_px", s.minPersonAreaPx, "smaller: status no person");
  s.joinGapFraction = p.declare("join_gap_fraction", s.joinGapFraction,
                                "pieces one above the other this close (fraction of the height) "
                                "are joined (a key-coloured belt); 0 = never");
  s.maxFilledHoleAreaPx = p.declare("max_filled_hole_area_px", s.maxFilledHoleAreaPx,
                                    "enclosed holes smaller than this are filled");
  s.holeKeyFraction = p.declare("hole_key_fraction", s.holeKeyFraction,
                                "enclosed holes with fewer key-like pixels than this are filled");
  s.minAreaFraction = p.declare("min_area_fraction", s.minAreaFraction,
                                "plausible person area, fraction of the image (min)");
  s.maxAreaFraction = p.declare("max_area_fraction", s.maxAreaFraction,
                                "plausible person area, fraction of the image (max)");
  o.publishDespilled = p.declare("despill", false, "publish camera/<view>/image_despilled");
  s.despillRadiusPx =
      p.declare("despill_radius_px", s.despillRadiusPx, "rim band despilled, pixels");
  o.platePath = p.declare("plate", std::string(), "clean plate path, {view} = the view name");
  o.publishPoints = p.declare("publish_points", false, "also fill Silhouette.chain_points");
  o.pngCompression = p.declare("png_compression", o.pngCompression, "mask PNG level 0..9");
  o.bestEffort = p.declare("best_effort", false, "best-effort QoS (live cameras)");

  o.views = views;
  if (method == "chroma_key") {
    s.method = SegmentMethod::kChromaKey;
  } else if (method == "plate_difference") {
    s.method = SegmentMethod::kPlateDifference;
  } else {
    return invalidArgument(str("segmenter: method '", method, "' (chroma_key, plate_difference)"));
  }
  if (keyMode == "auto") {
    s.keyMode = KeyMode::kAuto;
  } else if (keyMode == "given") {
    s.keyMode = KeyMode::kGiven;
  } else if (keyMode == "plate") {
    s.keyMode = KeyMode::kPlate;
  } else {
    return invalidArgument(str("segmenter: key_mode '", keyMode, "' (auto, given, plate)"));
  }
  if (key.size() != 3 ||
      std::any_of(key.begin(), key.end(), [](double v) { return !(v >= 0 && v <= 255); })) {
    return invalidArgument("segmenter: key_bgr needs three values in 0..255");
  }
  for (int c = 0; c < 3; ++c) s.keyColour[c] = cv::saturate_cast<uint8_t>(key[c]);
  s.despill = o.publishDespilled;
  return o;
}

Result<cv::Mat> decodeImage(const msgs::Image& image) {
  return decodeImage(image, image.data());
}

Result<cv::Mat> decodeImage(const msgs::Image& image, std::string_view data) {
  const std::string& enc = image.encoding();
  if (enc == "png" || enc == "jpeg" || enc == "jpg") {
    if (data.empty()) return invalidArgument(str("image: empty ", enc, " data"));
    cv::Mat buf(1, static_cast<int>(std::min<size_t>(data.size(), INT32_MAX)), CV_8U,
                const_cast<char*>(data.data()));
    cv::Mat img;
    try {
      img = cv::imdecode(buf, cv::IMREAD_COLOR);
    } catch (const cv::Exception& e) {
      return invalidArgument(str("image: cannot decode ", enc, ": ", e.what()));
    }
    if (img.empty()) return invalidArgument(str("image: cannot decode the ", enc, " data"));
    return img;
  }
  int channels = 0;
  int code = -1;  // conversion to BGR
  if (enc == "bgr8") {
    channels = 3;
  } else if (enc == "rgb8") {
    channels = 3;
    code = cv::COLOR_RGB2BGR;
  } else if (enc == "bgra8") {
    channels = 4;
    code = cv::COLOR_BGRA2BGR;
  } else if (enc == "rgba8") {
    channels = 4;
    code = cv::COLOR_RGBA2BGR;
  } else if (enc == "mono8" || enc == "mono16" || enc == "32FC1") {
    return invalidArgument(str("image: encoding '", enc, "' has no colour: cannot chroma-key"));
  } else {
    return invalidArgument(
        str("image: unknown encoding '", enc, "' (bgr8, rgb8, bgra8, rgba8, png, jpeg)"));
  }
  const int64_t w = image.width(), h = image.height();
  if (w <= 0 || h <= 0) return invalidArgument(str("image: zero size ", w, "x", h));
  if (w * h > kMaxPixels) return invalidArgument(str("image: absurd size ", w, "x", h));
  const int64_t row = w * channels;
  const int64_t step = image.step() == 0 ? row : image.step();
  if (step < row) return invalidArgument(str("image: step ", step, " < width * ", channels));
  const int64_t need = step * (h - 1) + row;
  if (static_cast<int64_t>(data.size()) < need) {
    return invalidArgument(
        str("image: ", data.size(), " bytes of data, ", w, "x", h, " ", enc, " needs ", need));
  }
  cv::Mat view(static_cast<int>(h), static_cast<int>(w), CV_8UC(channels),
               const_cast<char*>(data.data()), static_cast<size_t>(step));
  cv::Mat out;
  if (code < 0) {
    out = view.clone();
  } else {
    cv::cvtColor(view, out, code);
  }
  return out;
}

void toSilhouetteMessage(const Segmentation& seg, const msgs::Header& header, int width, int height,
                         const std::string& keyMode, bool withPoints, int pngCompression,
                         msgs::Silhouette* msg) {
  msg->Clear();
  *msg->mutable_header() = header;
  msg->set_width(static_cast<uint32_t>(std::max(0, width)));
  msg->set_height(static_cast<uint32_t>(std::max(0, height)));
  msg->set_status(toProto(seg.status));
  msg->set_flags(seg.flags);
  msg->set_reason(seg.reason);
  msg->set_key_b(seg.keyColour[0]);
  msg->set_key_g(seg.keyColour[1]);
  msg->set_key_r(seg.keyColour[2]);
  msg->set_key_mode(keyMode);
  if (seg.status != SegmentStatus::kOk) return;
  if (auto png = encodeMapPng(seg.mask, pngCompression)) msg->set_mask_png(std::move(*png));
  if (!seg.chain.empty()) {
    msg->set_chain_start_x(seg.chain.front().x);
    msg->set_chain_start_y(seg.chain.front().y);
    msg->set_chain_code(seg.chainCode.data(), seg.chainCode.size());
    if (withPoints) {
      auto* pts = msg->mutable_chain_points();
      pts->Reserve(static_cast<int>(2 * seg.chain.size()));
      for (const cv::Point& p : seg.chain) {
        pts->Add(p.x);
        pts->Add(p.y);
      }
    }
  }
  msg->set_bbox_x(seg.bbox.x);
  msg->set_bbox_y(seg.bbox.y);
  msg->set_bbox_width(seg.bbox.width);
  msg->set_bbox_height(seg.bbox.height);
  msg->set_area(static_cast<uint32_t>(seg.area));
}

Result<cv::Mat> decodeSilhouetteMask(const msgs::Silhouette& msg) {
  const int64_t w = msg.width(), h = msg.height();
  if (w <= 0 || h <= 0 || w * h > kMaxPixels) {
    return invalidArgument(str("silhouette: bad size ", w, "x", h));
  }
  if (msg.mask_png().empty()) return cv::Mat(cv::Mat::zeros(int(h), int(w), CV_8U));
  const std::string& d = msg.mask_png();
  cv::Mat buf(1, static_cast<int>(d.size()), CV_8U, const_cast<char*>(d.data()));
  cv::Mat m = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
  if (m.empty() || m.cols != w || m.rows != h) {
    return dataLoss("silhouette: mask_png does not decode to a width x height mask");
  }
  return m;
}

Result<std::vector<cv::Point>> decodeSilhouetteChain(const msgs::Silhouette& msg) {
  const std::string& c = msg.chain_code();
  if (msg.status() != msgs::Silhouette::STATUS_OK) return std::vector<cv::Point>{};
  auto pts = decodeChain({msg.chain_start_x(), msg.chain_start_y()},
                         std::vector<uint8_t>(c.begin(), c.end()));
  if (!pts) return dataLoss("silhouette: chain_code is not a closed Freeman chain");
  return std::move(*pts);
}

Result<SegmenterLogic> SegmenterLogic::create(const SegmenterNodeOptions& options) {
  MC_RETURN_IF_ERROR(options.validate());
  SegmenterLogic logic;
  logic.options_ = options;
  logic.options_.segmenter.despill = options.publishDespilled;
  logic.keyModeName_ = keyModeName(options.segmenter);
  for (const auto& v : options.views) {
    Segmenter s(logic.options_.segmenter);
    if (!options.platePath.empty()) {
      const std::string path = replaceAll(options.platePath, "{view}", v);
      cv::Mat plate = cv::imread(path, cv::IMREAD_COLOR);
      if (plate.empty()) return notFound(str("segmenter: cannot read clean plate '", path, "'"));
      MC_RETURN_IF_ERROR(s.setCleanPlate(plate));
    }
    logic.segmenters_.emplace(v, std::move(s));
  }
  return logic;
}

SegmenterLogic::Output SegmenterLogic::process(const std::string& view, const msgs::Image& image) {
  return process(view, image, image.data());
}

SegmenterLogic::Output SegmenterLogic::process(const std::string& view, const msgs::Image& image,
                                               std::string_view data) {
  Output out;
  msgs::Header header = image.header();
  if (header.frame_id().empty()) header.set_frame_id(view);
  auto it = segmenters_.find(view);
  auto img = decodeImage(image, data);
  if (it == segmenters_.end() || !img) {
    Segmentation bad;
    bad.status = SegmentStatus::kBadInput;
    bad.flags = kFlagEmpty;
    bad.reason = it == segmenters_.end() ? str("bad input: unknown view '", view, "'")
                                         : str("bad input: ", img.status().message());
    toSilhouetteMessage(bad, header, static_cast<int>(image.width()),
                        static_cast<int>(image.height()), keyModeName_, false, 1, &out.silhouette);
    return out;
  }
  it->second.segment(*img, &scratch_);
  toSilhouetteMessage(scratch_, header, img->cols, img->rows, keyModeName_, options_.publishPoints,
                      options_.pngCompression, &out.silhouette);
  if (options_.publishDespilled) {
    msgs::Image d;
    *d.mutable_header() = header;
    const cv::Mat& src = scratch_.despilled.empty() ? *img : scratch_.despilled;
    d.set_width(static_cast<uint32_t>(src.cols));
    d.set_height(static_cast<uint32_t>(src.rows));
    d.set_encoding("bgr8");
    d.set_step(static_cast<uint32_t>(src.cols * 3));
    std::string* bytes = d.mutable_data();
    bytes->resize(static_cast<size_t>(src.cols) * 3 * src.rows);
    for (int y = 0; y < src.rows; ++y) {
      std::memcpy(bytes->data() + static_cast<size_t>(y) * src.cols * 3, src.ptr(y),
                  static_cast<size_t>(src.cols) * 3);
    }
    out.despilled = std::move(d);
  }
  return out;
}

int runSegmenterNode(Node& node, const SegmenterNodeOptions& options) {
  auto logic = SegmenterLogic::create(options);
  if (!logic) {
    node.error(logic.status().message());
    return 1;
  }
  const QoS qos = options.bestEffort ? QoS::bestEffort(2) : QoS::reliable();
  std::vector<Publisher<msgs::Silhouette>> silPubs;
  std::vector<Publisher<msgs::Image>> despillPubs;
  std::vector<Subscription> subs;
  silPubs.reserve(options.views.size());
  despillPubs.reserve(options.views.size());
  for (size_t i = 0; i < options.views.size(); ++i) {
    const std::string& v = options.views[i];
    auto pub = node.advertise<msgs::Silhouette>("silhouette/" + v, qos);
    if (!pub) {
      node.error(pub.status().message());
      return 1;
    }
    silPubs.push_back(std::move(*pub));
    if (options.publishDespilled) {
      auto dp = node.advertise<msgs::Image>("camera/" + v + "/image_despilled", qos);
      if (!dp) {
        node.error(dp.status().message());
        return 1;
      }
      despillPubs.push_back(std::move(*dp));
    }
  }
  uint64_t processed = 0, failed = 0;
  for (size_t i = 0; i < options.views.size(); ++i) {
    const std::string v = options.views[i];
    auto sub = node.subscribe<msgs::Image>(
        "camera/" + v + "/image",
        [&, i, v](const msgs::Image& image, const MessageInfo& info) {
          // The image is decoded where the frame arrived (borrowed), not copied out first.
          auto out = logic->process(v, image, info.borrowedBytes(msgs::Image::kDataFieldNumber));
          ++processed;
          if (out.silhouette.status() != msgs::Silhouette::STATUS_OK) {
            if (++failed <= 10 || failed % 100 == 0) {
              node.warn(str(v, " #", image.header().seq(), ": ", out.silhouette.reason()));
            }
          }
          if (Status s = silPubs[i].publish(out.silhouette); !s.isOk()) node.warn(s.message());
          if (out.despilled && i < despillPubs.size()) {
            if (Status s = despillPubs[i].publish(*out.despilled); !s.isOk()) {
              node.warn(s.message());
            }
          }
        },
        qos, BorrowBytes{{msgs::Image::kDataFieldNumber}});
    if (!sub) {
      node.error(sub.status().message());
      return 1;
    }
    subs.push_back(std::move(*sub));
  }
  node.info(str("segmenting views ", join(options.views, ","), " (", keyModeName(options.segmenter),
                ")"));
  const int rc = node.spin();
  node.info(str("processed ", processed, " images, ", failed, " without a person"));
  return rc;
}

}  // namespace modelcap
