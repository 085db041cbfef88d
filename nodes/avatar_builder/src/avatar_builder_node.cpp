#include "modelcap/avatar_builder/avatar_builder_node.hpp"

#include <opencv2/core.hpp>

#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/feature_detector/feature_detector_node.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"

namespace modelcap {

Status AvatarBuilderNodeOptions::validate() const {
  if (views.empty()) return invalidArgument("avatar-builder: no views (parameter views)");
  for (size_t i = 0; i < views.size(); ++i) {
    for (size_t j = i + 1; j < views.size(); ++j) {
      if (views[i] == views[j])
        return invalidArgument(str("avatar-builder: view '", views[i], "' given twice"));
    }
  }
  if (pendingSets < 1) return invalidArgument("avatar-builder: pending_sets must be >= 1");
  if (pngCompression < 0 || pngCompression > 9) {
    return invalidArgument("avatar-builder: png_compression must be in 0..9");
  }
  if (Status s = builder.validate(); !s.isOk())
    return invalidArgument(str("avatar-builder: ", s.message()));
  return Status::ok();
}

Result<AvatarBuilderNodeOptions> declareAvatarBuilderParams(ParamSet& p) {
  AvatarBuilderNodeOptions o;
  AvatarBuilderOptions& b = o.builder;
  const std::vector<std::string> views =
      p.declare("views", std::vector<std::string>{"front", "left", "back", "right"},
                "view names: front,left or [front, left]");
  o.useImages =
      p.declare("use_images", o.useImages,
                "wait for camera/<view>/image and texture the avatar from it (false: grey)");
  o.rebuildEachSet = p.declare("rebuild_each_set", o.rebuildEachSet,
                               "build every complete frame set (default: the first good one, then "
                               "on avatar/rebuild)");
  o.pendingSets = p.declare("pending_sets", o.pendingSets,
                            "incomplete frame sets held before the oldest is dropped");
  o.pngCompression = p.declare("png_compression", o.pngCompression, "atlas PNG level 0..9");
  b.refine = p.declare("refine", b.refine,
                       "move the surface until it fits every silhouette (beyond the paper)");
  b.texture.size = p.declare("texture_size", b.texture.size, "atlas size, texels (power of two)");
  b.texture.delight = p.declare("delight", b.texture.delight,
                                "estimate the cameras' lighting and store the albedo");
  b.smoothness =
      p.declare("smoothness", b.smoothness,
                "edge smoothness of the displacement field against the views' estimates");
  b.maxRoleAngleDeg = p.declare("max_role_angle", b.maxRoleAngleDeg,
                                "degrees a view may be off front/back/left/right to be built from");
  o.views = views;
  return o;
}

namespace {
std::vector<bool> requiredSlots(const AvatarBuilderNodeOptions& o) {
  std::vector<bool> r;
  for (size_t v = 0; v < o.views.size(); ++v) {
    r.push_back(true);         // silhouette
    r.push_back(true);         // features
    r.push_back(o.useImages);  // image
  }
  return r;
}
}  // namespace

AvatarBuilderLogic::AvatarBuilderLogic(const AvatarBuilderNodeOptions& options)
    : options_(options),
      builder_(options.builder),
      sync_(requiredSlots(options), static_cast<size_t>(options.pendingSets)),
      cameras_(options.views.size()),
      calibrationErrors_(options.views.size()) {}

Result<std::unique_ptr<AvatarBuilderLogic>> AvatarBuilderLogic::create(
    const AvatarBuilderNodeOptions& options) {
  MC_RETURN_IF_ERROR(options.validate());
  return std::unique_ptr<AvatarBuilderLogic>(new AvatarBuilderLogic(options));
}

void AvatarBuilderLogic::onCalibration(const std::string& view, const msgs::CameraCalibration& c,
                                       std::vector<std::string>* warnings) {
  for (size_t i = 0; i < options_.views.size(); ++i) {
    if (options_.views[i] != view) continue;
    auto cam = fromCalibrationMsg(c);
    if (!cam) {
      calibrationErrors_[i] = cam.status().message();
      cameras_[i].reset();
      warnings->push_back(str("calibration of ", view, " refused: ", cam.status().message()));
      return;
    }
    cam->name = view;
    cameras_[i] = *cam;
    calibrationErrors_[i].clear();
  }
}

AvatarBuilderLogic::Output AvatarBuilderLogic::onSilhouette(const std::string& view,
                                                            const msgs::Silhouette& s) {
  return add(view, kSilhouette, s.header(), s);
}
AvatarBuilderLogic::Output AvatarBuilderLogic::onFeatures(const std::string& view,
                                                          const msgs::BodyFeatures& f) {
  return add(view, kFeatures, f.header(), f);
}
AvatarBuilderLogic::Output AvatarBuilderLogic::onImage(const std::string& view,
                                                       const msgs::Image& im) {
  if (!options_.useImages) return {};
  return add(view, kImage, im.header(), im);
}

AvatarBuilderLogic::Output AvatarBuilderLogic::add(const std::string& view, Kind kind,
                                                   const msgs::Header& header, Item item) {
  Output out;
  size_t v = 0;
  while (v < options_.views.size() && options_.views[v] != view) ++v;
  if (v == options_.views.size()) return out;
  // Nothing to build: do not keep the stream's messages either.
  if (!wantBuild_ && !options_.rebuildEachSet) return out;
  const FrameKey key{header.seq(), header.stamp_ns()};
  for (auto& set : sync_.add(v * kKinds + kind, key, std::move(item))) {
    if (!set.complete) {
      std::vector<std::string> missing;
      static const char* kKindName[] = {"silhouette", "features", "image"};
      for (size_t slot : set.missing) {
        missing.push_back(str(kKindName[slot % kKinds], " of ", options_.views[slot / kKinds]));
      }
      out.warnings.push_back(str("frame set #", set.key.seq, " dropped incomplete (no ",
                                 join(missing, ", no "), ") after ", options_.pendingSets,
                                 " newer sets started"));
      continue;
    }
    if (wantBuild_ || options_.rebuildEachSet) build(set, &out);
  }
  return out;
}

void AvatarBuilderLogic::build(const FrameSetSync<Item>::Set& set, Output* out) {
  std::vector<AvatarInputView> inputs;
  std::vector<std::string> problems;
  for (size_t v = 0; v < options_.views.size(); ++v) {
    const std::string& name = options_.views[v];
    if (!cameras_[v]) {
      problems.push_back(
          calibrationErrors_[v].empty()
              ? str("no calibration of view '", name, "' arrived (camera/", name, "/calibration)")
              : str("the calibration of view '", name, "' was refused (", calibrationErrors_[v],
                    ")"));
      continue;
    }
    AvatarInputView in;
    in.camera = *cameras_[v];
    const auto& sil = std::get<msgs::Silhouette>(*set.items[v * kKinds + kSilhouette]);
    const auto& feat = std::get<msgs::BodyFeatures>(*set.items[v * kKinds + kFeatures]);
    if (sil.status() == msgs::Silhouette::STATUS_OK) {
      auto mask = decodeSilhouetteMask(sil);
      if (!mask) {
        problems.push_back(
            str("the silhouette of '", name, "' does not decode (", mask.status().message(), ")"));
        continue;
      }
      in.mask = *mask;
      in.keyColour = cv::Vec3b(static_cast<uchar>(sil.key_b()), static_cast<uchar>(sil.key_g()),
                               static_cast<uchar>(sil.key_r()));
    } else {
      in.mask = cv::Mat::zeros(in.camera.height, in.camera.width, CV_8U);
    }
    auto f = fromBodyFeaturesMessage(feat);
    if (!f) {
      problems.push_back(
          str("the features of '", name, "' do not decode (", f.status().message(), ")"));
      continue;
    }
    in.features = std::move(*f);
    if (options_.useImages && set.items[v * kKinds + kImage]) {
      auto img = decodeImage(std::get<msgs::Image>(*set.items[v * kKinds + kImage]));
      if (img) {
        in.image = *img;
      } else {
        out->warnings.push_back(str("image of '", name, "' #", set.key.seq,
                                    " does not decode: its view gives no texture (",
                                    img.status().message(), ")"));
      }
    }
    inputs.push_back(std::move(in));
  }
  Avatar avatar;
  if (!problems.empty() && inputs.size() < 2) {
    avatar.status = AvatarStatus::kFailed;
    avatar.reason = str("Cannot build: ", join(problems, "; "), ".");
  } else {
    avatar = builder_.build(inputs);
    if (!problems.empty()) {
      avatar.reason = str(avatar.reason == "ok" ? "" : avatar.reason + " ",
                          "Left out: ", join(problems, "; "), ".");
      if (avatar.status == AvatarStatus::kOk) avatar.status = AvatarStatus::kPartial;
      avatar.flags |= kAvatarBadView;
    }
  }
  ++builds_;
  avatar.stampNs = set.key.stampNs;
  avatar.seq = set.key.seq;
  if (!avatar.built()) {
    // Publish a failure once per reason, and try the next set; a failed rebuild leaves the
    // good avatar that is latched in place.
    if (built_) {
      out->warnings.push_back(str("frame set #", set.key.seq, ": the rebuild failed (",
                                  avatar.reason,
                                  "); the avatar published before stays; trying the next set"));
      return;
    }
    if (avatar.reason != lastFailure_) {
      lastFailure_ = avatar.reason;
      out->avatar = toMessage(avatar, options_.pngCompression);
    }
    out->warnings.push_back(str("frame set #", set.key.seq, ": no avatar: ", avatar.reason));
    return;
  }
  lastFailure_.clear();
  built_ = true;
  wantBuild_ = options_.rebuildEachSet;
  if (!wantBuild_) sync_.clear();  // the half-gathered sets after it are not needed
  out->avatar = toMessage(avatar, options_.pngCompression);
}

int runAvatarBuilderNode(Node& node, const AvatarBuilderNodeOptions& options) {
  auto created = AvatarBuilderLogic::create(options);
  if (!created) {
    node.error(created.status().message());
    return 1;
  }
  AvatarBuilderLogic& logic = **created;
  auto pub = node.advertise<msgs::Avatar>("avatar", QoS::latched(1));
  if (!pub) {
    node.error(pub.status().message());
    return 1;
  }
  std::vector<Subscription> subs;
  auto keep = [&](Result<Subscription> sub) {
    if (!sub) {
      node.error(sub.status().message());
      return false;
    }
    subs.push_back(std::move(*sub));
    return true;
  };
  auto handle = [&](AvatarBuilderLogic::Output out) {
    for (const auto& w : out.warnings) node.warn(w);
    if (!out.avatar) return;
    const auto& a = *out.avatar;
    node.info(str("avatar #", a.header().seq(), ": ", msgs::Avatar::Status_Name(a.status()), ": ",
                  a.reason()));
    if (Status s = pub->publish(a); !s.isOk()) node.warn(s.message());
  };
  for (const std::string& v : options.views) {
    if (!keep(node.subscribe<msgs::CameraCalibration>(
            "camera/" + v + "/calibration",
            [&, v](const msgs::CameraCalibration& c, const MessageInfo&) {
              std::vector<std::string> w;
              logic.onCalibration(v, c, &w);
              for (const auto& x : w) node.warn(x);
            },
            QoS::latched(1))))
      return 1;
    if (!keep(node.subscribe<msgs::Silhouette>(
            "silhouette/" + v, [&, v](const msgs::Silhouette& s, const MessageInfo&) {
              handle(logic.onSilhouette(v, s));
            })))
      return 1;
    if (!keep(node.subscribe<msgs::BodyFeatures>(
            "features/" + v, [&, v](const msgs::BodyFeatures& f, const MessageInfo&) {
              handle(logic.onFeatures(v, f));
            })))
      return 1;
    if (options.useImages &&
        !keep(node.subscribe<msgs::Image>(
            "camera/" + v + "/image",
            [&, v](const msgs::Image& im, const MessageInfo&) { handle(logic.onImage(v, im)); })))
      return 1;
  }
  if (!keep(node.subscribe<msgs::Header>(
          "avatar/rebuild", [&](const msgs::Header&, const MessageInfo&) {
            node.info("rebuild asked: the next complete frame set is built");
            logic.requestRebuild();
          })))
    return 1;
  node.info(str("building the avatar from views ", join(options.views, ","),
                options.useImages ? " (silhouettes, features and images)"
                                  : " (silhouettes and features, no texture)"));
  const int rc = node.spin();
  node.info(str("built ", logic.builds(), " time(s); ",
                logic.hasAvatar() ? "an avatar is published" : "no avatar", ", ",
                logic.pendingSets(), " incomplete sets left"));
  return rc;
}

}  // namespace modelcap
