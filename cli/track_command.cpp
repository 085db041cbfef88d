// `modelcap track` and `modelcap eval tracking`: the person's motion from a capture folder,
// and its error against the studio's truth (docs/tracking.md).
#include <unistd.h>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "commands.hpp"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/evaluation/tracking_eval.hpp"
#include "modelcap/export/export.hpp"
#include "modelcap/graph/type_support.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/track/track_capture.hpp"

namespace modelcap::cli {
namespace {

namespace fs = std::filesystem;

struct TrackArgs {
  std::string dir;
  std::string avatar;
  std::string out;
  std::string views;
  std::string dofs = "paper21";
  int first = 0;
  int frames = -1;
  double fps = 25.0;
  bool overlays = true;
  bool quiet = false;
};

// One frame's picture: every view with the tracked avatar's outline (green) and skeleton.
cv::Mat overlay(const std::vector<cv::Mat>& images, const std::vector<Camera>& cams,
                const Avatar& avatar, const KinematicModel& model, const TrackResult& r) {
  const TriMesh posed = skin(avatar.mesh, model, r.pose);
  const RenderMesh mesh = toRenderMesh(posed);
  Renderer renderer;
  std::vector<cv::Mat> tiles;
  for (size_t v = 0; v < cams.size(); ++v) {
    cv::Mat img = images[v].clone();
    RenderOutput out;
    if (renderer.render(mesh, cams[v], RenderOptions{}, &out).isOk()) {
      std::vector<std::vector<cv::Point>> contours;
      cv::findContours(out.mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
      cv::drawContours(img, contours, -1, cv::Scalar(0, 255, 0), 1, cv::LINE_AA);
    }
    const Skeleton& sk = model.skeleton();
    for (int j = 1; j < sk.size(); ++j) {
      const auto a = cams[v].project(r.joints[static_cast<size_t>(j)]);
      const auto b = cams[v].project(r.joints[static_cast<size_t>(sk.joint(j).parent)]);
      if (!a.inFront || !b.inFront) continue;
      cv::line(img, cv::Point2d(a.pixel.x(), a.pixel.y()), cv::Point2d(b.pixel.x(), b.pixel.y()),
               cv::Scalar(40, 40, 230), 2, cv::LINE_AA);
    }
    cv::putText(img, str(cams[v].name, "  ", toString(r.status)), cv::Point(8, 20),
                cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    tiles.push_back(img);
  }
  cv::Mat row;
  cv::hconcat(tiles, row);
  return row;
}

int runTrack(const TrackArgs& a) {
  TrackCaptureOptions o;
  if (a.dofs == "paper21") {
    o.tracker.dofs = DofSet::kPaper21;
  } else if (a.dofs == "full") {
    o.tracker.dofs = DofSet::kFull;
  } else {
    return fail(str("--dofs ", a.dofs, ": give paper21 (the paper's 21) or full (41)"));
  }
  if (!a.views.empty()) o.views = split(a.views, ',');
  o.firstFrame = a.first;
  o.maxFrames = a.frames;
  if (!(a.fps > 0 && a.fps <= 1000))
    return fail(str("--fps ", a.fps, ": give a rate in (0, 1000]"));
  if (auto s = o.validate(); !s.isOk()) return fail(s.message());
  auto avatar = a.avatar == "groundtruth" ? groundTruthAvatar(a.dir) : readAvatarFile(a.avatar);
  if (!avatar) return fail(avatar.status().message());
  if (!avatar->built())
    return fail(
        str(a.avatar, ": the avatar is FAILED (", avatar->reason, "): build a good one first"));
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) return fail(str(a.out, ": cannot create the folder (", ec.message(), ")"));
  const bool tty = isatty(STDERR_FILENO) && !a.quiet;
  auto tracked = trackCapture(a.dir, *avatar, o, [&](int done, int total) {
    if (tty) std::fprintf(stderr, "\rtracking: %d/%d frames", done, total);
  });
  if (tty) std::fprintf(stderr, "\n");
  if (!tracked) return fail(tracked.status().message());
  const KinematicModel model(avatar->skeleton, o.tracker.dofs);

  // poses.mcap: the /pose messages, at the frames' stamps.
  bag::WriterOptions wo;
  auto writer = bag::McapWriter::open(a.out + "/poses.mcap", wo);
  if (!writer) return fail(writer.status().message());
  const TypeInfo& t = typeInfoOf<msgs::BodyPose>();
  auto ch = (*writer)->addProtobufTopic("/pose", t.name, t.descriptorSet);
  if (!ch) return fail(ch.status().message());
  // The avatar the poses drive, on /avatar first (as a recording of the graph holds it): the
  // file is self-contained for 'modelcap eval tracking' and 'modelcap export'.
  {
    const TypeInfo& at = typeInfoOf<msgs::Avatar>();
    auto ach = (*writer)->addProtobufTopic("/avatar", at.name, at.descriptorSet);
    if (!ach) return fail(ach.status().message());
    const uint64_t stamp =
        tracked->frames.empty()
            ? 0
            : static_cast<uint64_t>(std::llround(tracked->frames[0] * 1e9 / a.fps));
    std::string bytes;
    toMessage(*avatar).SerializeToString(&bytes);
    if (auto s = (*writer)->write(*ach, 0, stamp, stamp, bytes); !s.isOk())
      return fail(s.message());
  }
  MotionClip clip;
  clip.fps = a.fps;
  int lost = 0;
  std::vector<std::string> viewNames;
  for (const auto& c : tracked->cameras) viewNames.push_back(c.name);
  for (size_t i = 0; i < tracked->results.size(); ++i) {
    const TrackResult& r = tracked->results[i];
    msgs::Header h;
    h.set_seq(static_cast<uint64_t>(tracked->frames[i]));
    h.set_stamp_ns(static_cast<int64_t>(std::llround(tracked->frames[i] * 1e9 / a.fps)));
    h.set_frame_id("world");
    msgs::BodyPose m = trackResultToMessage(model, r, h, viewNames);
    std::string bytes;
    m.SerializeToString(&bytes);
    const uint64_t stamp = static_cast<uint64_t>(h.stamp_ns());
    if (auto s = (*writer)->write(*ch, static_cast<uint32_t>(i), stamp, stamp, bytes); !s.isOk())
      return fail(s.message());
    clip.frames.push_back(r.pose);
    lost += r.status == TrackStatus::kLost;
  }
  if (auto s = (*writer)->close(); !s.isOk()) return fail(s.message());
  if (auto s = writeAvatarBvh(a.out + "/motion.bvh", model, clip); !s.isOk())
    return fail(s.message());

  if (a.overlays) {
    fs::create_directories(a.out + "/overlays", ec);
    CaptureOpenOptions oo;
    oo.views.clear();
    for (const auto& c : tracked->cameras) oo.views.push_back(c.name);
    auto folder = openCaptureFolder(a.dir, oo);
    if (!folder) return fail(folder.status().message());
    std::vector<cv::Mat> sheetTiles;
    const size_t n = tracked->results.size();
    for (size_t i = 0; i < n; ++i) {
      std::vector<cv::Mat> images;
      for (size_t v = 0; v < tracked->cameras.size(); ++v) {
        auto img = readCaptureImage(*folder, static_cast<int>(v), tracked->frames[i]);
        if (!img) return fail(img.status().message());
        images.push_back(*img);
      }
      const cv::Mat pic = overlay(images, tracked->cameras, *avatar, model, tracked->results[i]);
      if (auto s =
              writePng(str(a.out, "/overlays/", frameFileName(tracked->frames[i], ".png")), pic);
          !s.isOk()) {
        return fail(s.message());
      }
      // The contact sheet: 8 frames spread over the clip, the first view of each.
      const size_t every = std::max<size_t>(1, n / 8);
      if (i % every == 0 && sheetTiles.size() < 8) {
        cv::Mat first =
            pic(cv::Rect(0, 0, tracked->cameras[0].width, tracked->cameras[0].height)).clone();
        cv::putText(first, str("frame ", tracked->frames[i]), cv::Point(8, first.rows - 12),
                    cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
        cv::resize(first, first, cv::Size(320, first.rows * 320 / first.cols));
        sheetTiles.push_back(first);
      }
    }
    if (!sheetTiles.empty()) {
      while (sheetTiles.size() % 4)
        sheetTiles.push_back(cv::Mat::zeros(sheetTiles[0].size(), CV_8UC3));
      std::vector<cv::Mat> rows;
      for (size_t k = 0; k < sheetTiles.size(); k += 4) {
        cv::Mat r;
        cv::hconcat(std::vector<cv::Mat>(sheetTiles.begin() + static_cast<long>(k),
                                         sheetTiles.begin() + static_cast<long>(k + 4)),
                    r);
        rows.push_back(r);
      }
      cv::Mat sheet;
      cv::vconcat(rows, sheet);
      if (auto s = writePng(a.out + "/sheet.png", sheet); !s.isOk()) return fail(s.message());
    }
  }
  std::printf(
      "tracked %zu frames in %zu views (%s, %d DOF): %d LOST; %.1f frames/s (tracking alone)\n",
      tracked->results.size(), tracked->cameras.size(), a.dofs.c_str(), model.numParams(), lost,
      tracked->results.size() / std::max(tracked->seconds, 1e-9));
  std::printf("wrote %s/poses.mcap (/pose), motion.bvh%s\n", a.out.c_str(),
              a.overlays ? ", overlays/, sheet.png" : "");
  return 0;
}

struct TrackEvalArgs {
  std::string dir;
  std::string poses;
  std::string avatar;  // overrides the recording's /avatar
  bool json = false;
  bool quiet = false;
};

int runTrackEval(const TrackEvalArgs& a) {
  auto rec = readPoseRecording(a.poses);
  if (!rec) return fail(rec.status().message());
  if (rec->poses.empty())
    return fail(str(a.poses, ": no /pose message: give the poses.mcap 'modelcap track' wrote"));
  std::optional<Avatar>& recorded = rec->avatar;
  if (a.avatar.empty() && !rec->avatarProblem.empty())
    std::fprintf(stderr, "note: %s: no reprojection IoU (give --avatar)\n",
                 rec->avatarProblem.c_str());
  if (!a.avatar.empty()) {
    auto av = a.avatar == "groundtruth" ? groundTruthAvatar(a.dir) : readAvatarFile(a.avatar);
    if (!av) return fail(av.status().message());
    recorded = std::move(*av);
  }
  const bool tty = isatty(STDERR_FILENO) && !a.quiet;
  auto e =
      evaluateTracking(a.dir, rec->poses, recorded ? &*recorded : nullptr, [&](int done, int n) {
        if (tty) std::fprintf(stderr, "\revaluating: %d/%d poses", done, n);
      });
  if (tty) std::fprintf(stderr, "\n");
  if (!e) return fail(e.status().message());
  std::cout << (a.json ? trackingEvaluationJson(*e) : formatTrackingEvaluation(*e));
  return 0;
}

}  // namespace

void addTrackCommand(CLI::App& app, Globals& /*g*/, Runner& run) {
  auto a = std::make_shared<TrackArgs>();
  auto* t = app.add_subcommand(
      "track",
      "Track the person through a capture folder (paper section 3: silhouette correspondences, "
      "least-squares inverse kinematics by SVD) from the avatar's capture pose; writes "
      "OUT/poses.mcap (/pose), motion.bvh, overlays/ and sheet.png (docs/tracking.md)");
  t->add_option("dir", a->dir, "Capture folder (docs/capture-folder.md)")
      ->required()
      ->check(CLI::ExistingDirectory);
  t->add_option(
       "--avatar", a->avatar,
       "avatar.binpb from 'modelcap avatar build', or 'groundtruth' (the studio's own subject: "
       "the tracker's upper bound)")
      ->required();
  t->add_option("--out", a->out, "Output folder (created)")->required();
  t->add_option("--views", a->views,
                "Comma-separated views (default: every front, back, left, right view)");
  t->add_option("--dofs", a->dofs, "paper21 (the paper's 21 degrees of freedom) or full (41)")
      ->capture_default_str();
  t->add_option("--first", a->first, "First frame (the avatar's capture pose)")
      ->capture_default_str();
  t->add_option("--frames", a->frames, "Frames to track (-1: all)")->capture_default_str();
  t->add_option("--fps", a->fps, "Frame rate of the capture (for stamps and the BVH)")
      ->capture_default_str();
  t->add_flag("!--no-overlays", a->overlays, "Skip the overlay pictures");
  t->add_flag("--quiet", a->quiet, "No progress on stderr");
  t->callback([a, &run] { run = [a] { return runTrack(*a); }; });
}

void addTrackEvalCommand(CLI::App& eval, Runner& run) {
  auto a = std::make_shared<TrackEvalArgs>();
  auto* t = eval.add_subcommand(
      "tracking",
      "Measure tracked poses (poses.mcap from 'modelcap track') against the studio's ground truth: "
      "MPJPE per frame and joint, angle errors, forearm pronation, reprojection IoU per view, "
      "frames lost");
  t->add_option("dir", a->dir, "Capture folder with groundtruth/")
      ->required()
      ->check(CLI::ExistingDirectory);
  t->add_option("poses", a->poses, "poses.mcap")->required()->check(CLI::ExistingFile);
  t->add_option("--avatar", a->avatar,
                "The avatar for the reprojection IoU (default: the recording's /avatar; "
                "'groundtruth' for the studio's subject)");
  t->add_flag("--json", a->json, "One JSON object instead of tables");
  t->add_flag("--quiet", a->quiet, "No progress on stderr");
  t->callback([a, &run] { run = [a] { return runTrackEval(*a); }; });
}

}  // namespace modelcap::cli
