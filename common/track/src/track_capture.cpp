#include "modelcap/track/track_capture.hpp"

#include <chrono>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/studio/capture_folder.hpp"

namespace modelcap {

Status TrackCaptureOptions::validate() const {
  MC_RETURN_IF_ERROR(tracker.validate());
  if (firstFrame < 0) return invalidArgument("frames count from 0");
  if (maxFrames == 0 || maxFrames < -1)
    return invalidArgument("give 1 or more frames, or -1 for all");
  return segmenter.validate();
}

Result<TrackedCapture> trackCapture(const std::string& dir, const Avatar& avatar,
                                    const TrackCaptureOptions& o,
                                    const std::function<void(int, int)>& progress) {
  MC_RETURN_IF_ERROR(o.validate());
  if (!avatar.built())
    return failedPrecondition(
        str("the avatar is FAILED (", avatar.reason, "): build a good one first"));
  CaptureOpenOptions oo;
  oo.views = o.views;
  auto folder = openCaptureFolder(dir, oo);
  if (!folder.isOk()) return folder.status();
  TrackedCapture out;
  std::vector<int> use;
  for (size_t v = 0; v < folder->cameras.size(); ++v) {
    if (!o.views.empty() ||
        orthogonalRole(folder->cameras[v], AvatarBuilderOptions{}.maxRoleAngleDeg)) {
      use.push_back(static_cast<int>(v));
      out.cameras.push_back(folder->cameras[v]);
    }
  }
  if (use.empty())
    return invalidArgument(str(dir, ": no view is front, back, left or right: give --views"));
  const int first = o.firstFrame;
  if (first >= folder->frames) {
    return invalidArgument(str(dir, ": has ", folder->frames, " frame(s); the first frame ", first,
                               " is past the end"));
  }
  const int last = o.maxFrames < 0 ? folder->frames : std::min(folder->frames, first + o.maxFrames);
  std::vector<Segmenter> segmenters;
  for (size_t k = 0; k < use.size(); ++k) segmenters.emplace_back(o.segmenter);
  Tracker tracker(avatar, o.tracker);
  double seconds = 0;
  for (int f = first; f < last; ++f) {
    std::vector<TrackerView> views(use.size());
    for (size_t k = 0; k < use.size(); ++k) {
      auto img = readCaptureImage(*folder, use[k], f);
      if (!img.isOk()) return img.status();
      Segmentation seg;
      segmenters[k].segment(*img, &seg);
      views[k].camera = out.cameras[k];
      views[k].mask = seg.mask.empty() ? cv::Mat::zeros(img->size(), CV_8U) : seg.mask;
    }
    const auto t0 = std::chrono::steady_clock::now();
    out.results.push_back(tracker.track(views));
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out.frames.push_back(f);
    out.stampsNs.push_back(static_cast<int64_t>(std::llround(f * 1e9 / 25.0)));
    if (progress) progress(f - first + 1, last - first);
  }
  out.seconds = seconds;
  return out;
}

msgs::BodyPose trackResultToMessage(const KinematicModel& model, const TrackResult& r,
                                    const msgs::Header& header,
                                    const std::vector<std::string>& views) {
  msgs::BodyPose m = poseToMessage(model, r.pose, header);
  m.set_status(r.status == TrackStatus::kTracking    ? msgs::BodyPose::STATUS_TRACKING
               : r.status == TrackStatus::kUncertain ? msgs::BodyPose::STATUS_UNCERTAIN
                                                     : msgs::BodyPose::STATUS_LOST);
  m.set_reason(r.reason);
  m.set_residual_px(r.residualPx);
  m.set_iterations(static_cast<uint32_t>(r.iterations));
  for (size_t v = 0; v < views.size() && v < r.correspondences.size(); ++v) {
    auto* c = m.add_correspondences();
    c->set_view(views[v]);
    c->set_used(static_cast<uint32_t>(r.correspondences[v]));
  }
  return m;
}

}  // namespace modelcap
