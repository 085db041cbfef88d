#include "modelcap/tracker/tracker_node.hpp"

#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"
#include "modelcap/track/track_capture.hpp"

namespace modelcap {

Status TrackerNodeOptions::validate() const {
  if (views.empty()) return invalidArgument("tracker: no views (parameter views)");
  for (size_t i = 0; i < views.size(); ++i) {
    for (size_t j = i + 1; j < views.size(); ++j) {
      if (views[i] == views[j])
        return invalidArgument(str("tracker: view '", views[i], "' given twice"));
    }
  }
  if (pendingSets < 1) return invalidArgument("tracker: pending_sets must be >= 1");
  if (Status s = tracker.validate(); !s.isOk())
    return invalidArgument(str("tracker: ", s.message()));
  return Status::ok();
}

Result<TrackerNodeOptions> declareTrackerParams(ParamSet& p) {
  TrackerNodeOptions o;
  TrackerOptions& t = o.tracker;
  const std::vector<std::string> views =
      p.declare("views", std::vector<std::string>{"front", "left", "back", "right"},
                "view names: front,left or [front, left]");
  const std::string dofs =
      p.declare("dofs", std::string("paper21"), "paper21 (the paper's 21 DOF) or full (41)");
  o.pendingSets = p.declare("pending_sets", o.pendingSets,
                            "incomplete frame sets held before the oldest is dropped");
  t.maxIterations =
      p.declare("max_iterations", t.maxIterations, "Gauss-Newton steps per frame set");
  t.searchPx = p.declare("search_px", t.searchPx,
                         "how far along a line the person's rim is looked for, pixels");
  t.constantVelocity =
      p.declare("constant_velocity", t.constantVelocity, "predict each set from the last two");
  t.swapHypotheses = p.declare("swap_hypotheses", t.swapHypotheses,
                               "try the legs' and arms' left/right swap when the fit is loose");
  if (dofs == "paper21") {
    t.dofs = DofSet::kPaper21;
  } else if (dofs == "full") {
    t.dofs = DofSet::kFull;
  } else {
    return invalidArgument(str("tracker: dofs '", dofs, "': give paper21 or full"));
  }
  o.views = views;
  return o;
}

TrackerLogic::TrackerLogic(const TrackerNodeOptions& o)
    : options_(o),
      sync_(std::vector<bool>(o.views.size(), true), static_cast<size_t>(o.pendingSets)),
      cameras_(o.views.size()) {}

Result<std::unique_ptr<TrackerLogic>> TrackerLogic::create(const TrackerNodeOptions& options) {
  MC_RETURN_IF_ERROR(options.validate());
  return std::unique_ptr<TrackerLogic>(new TrackerLogic(options));
}

void TrackerLogic::onCalibration(const std::string& view, const msgs::CameraCalibration& c,
                                 std::vector<std::string>* warnings) {
  for (size_t i = 0; i < options_.views.size(); ++i) {
    if (options_.views[i] != view) continue;
    auto cam = fromCalibrationMsg(c);
    if (!cam) {
      cameras_[i].reset();
      warnings->push_back(str("calibration of ", view, " refused: ", cam.status().message()));
      return;
    }
    cam->name = view;
    cameras_[i] = *cam;
  }
}

std::vector<TrackerLogic::Output> TrackerLogic::onAvatar(const msgs::Avatar& m) {
  auto warn = [](std::string w) {
    Output o;
    o.warnings.push_back(std::move(w));
    return std::vector<Output>{std::move(o)};
  };
  auto a = fromMessage(m);
  if (!a.isOk())
    return warn(
        str("the avatar message is broken (", a.status().message(), "): not tracking with it"));
  if (!a->built())
    return warn(str("the avatar is FAILED (", a->reason, "): waiting for a good one"));
  avatar_ = std::move(*a);
  tracker_ = std::make_unique<Tracker>(*avatar_, options_.tracker);
  std::vector<Output> out;
  for (const auto& set : held_) out.push_back(trackSet(set));
  held_.clear();
  return out;
}

std::vector<TrackerLogic::Output> TrackerLogic::onSilhouette(const std::string& view,
                                                             const msgs::Silhouette& s) {
  std::vector<Output> out;
  size_t v = 0;
  while (v < options_.views.size() && options_.views[v] != view) ++v;
  if (v == options_.views.size()) return out;
  for (auto& set : sync_.add(v, {s.header().seq(), s.header().stamp_ns()}, s)) {
    if (!set.complete) {
      std::vector<std::string> missing;
      for (size_t k : set.missing) missing.push_back(options_.views[k]);
      Output o;
      o.warnings.push_back(
          str("frame set #", set.key.seq, " dropped: no silhouette from ", join(missing, ", ")));
      out.push_back(std::move(o));
      continue;
    }
    out.push_back(trackSet(set));
  }
  return out;
}

TrackerLogic::Output TrackerLogic::trackSet(const FrameSetSync<msgs::Silhouette>::Set& set) {
  Output out;
  if (!tracker_) {
    if (!saidNoAvatar_)
      out.warnings.push_back(str("no avatar yet (topic avatar): the last ", options_.pendingSets,
                                 " frame sets are held until one arrives"));
    saidNoAvatar_ = true;
    held_.push_back(set);
    if (held_.size() > static_cast<size_t>(options_.pendingSets)) held_.erase(held_.begin());
    return out;
  }
  std::vector<TrackerView> views;
  std::vector<std::string> problems;
  for (size_t v = 0; v < options_.views.size(); ++v) {
    if (!cameras_[v]) {
      problems.push_back(str("no calibration of view '", options_.views[v], "'"));
      continue;
    }
    const msgs::Silhouette& s = *set.items[v];
    TrackerView tv;
    tv.camera = *cameras_[v];
    if (s.status() == msgs::Silhouette::STATUS_OK) {
      auto mask = decodeSilhouetteMask(s);
      if (!mask) {
        problems.push_back(str("the silhouette of '", options_.views[v], "' does not decode"));
        continue;
      }
      tv.mask = *mask;
    } else {
      tv.mask = cv::Mat::zeros(tv.camera.height, tv.camera.width, CV_8U);
    }
    if (tv.mask.size() != cv::Size(tv.camera.width, tv.camera.height)) {
      problems.push_back(
          str("the silhouette of '", options_.views[v], "' is not the calibration's size"));
      continue;
    }
    views.push_back(std::move(tv));
  }
  const KinematicModel& model = tracker_->model();
  msgs::Header h;
  h.set_seq(set.key.seq);
  h.set_stamp_ns(set.key.stampNs);
  h.set_frame_id("world");
  TrackResult r;
  if (views.empty()) {
    r.status = TrackStatus::kLost;
    r.reason = str("no usable view: ", join(problems, "; "));
    r.pose = model.zeroPose();
  } else {
    r = tracker_->track(views);
    if (!problems.empty()) r.reason = str(r.reason, "; left out: ", join(problems, "; "));
  }
  std::vector<std::string> names;
  for (const auto& v : views) names.push_back(v.camera.name);
  out.pose = trackResultToMessage(model, r, h, names);
  ++tracked_;
  return out;
}

int runTrackerNode(Node& node, const TrackerNodeOptions& options) {
  auto created = TrackerLogic::create(options);
  if (!created) {
    node.error(created.status().message());
    return 1;
  }
  TrackerLogic& logic = **created;
  auto pub = node.advertise<msgs::BodyPose>("pose");
  if (!pub) {
    node.error(pub.status().message());
    return 1;
  }
  auto publish = [&](const TrackerLogic::Output& o) {
    for (const auto& w : o.warnings) node.warn(w);
    if (o.pose) {
      if (Status st = pub->publish(*o.pose); !st.isOk()) node.warn(st.message());
    }
  };
  std::vector<Subscription> subs;
  auto keep = [&](Result<Subscription> sub) {
    if (!sub) {
      node.error(sub.status().message());
      return false;
    }
    subs.push_back(std::move(*sub));
    return true;
  };
  if (!keep(node.subscribe<msgs::Avatar>(
          "avatar",
          [&](const msgs::Avatar& a, const MessageInfo&) {
            for (auto& o : logic.onAvatar(a)) publish(o);
          },
          QoS::latched(1))))
    return 1;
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
              for (auto& o : logic.onSilhouette(v, s)) publish(o);
            })))
      return 1;
  }
  node.info(str("tracking in views ", join(options.views, ",")));
  const int rc = node.spin();
  node.info(str("tracked ", logic.tracked(), " frame sets"));
  return rc;
}

}  // namespace modelcap
