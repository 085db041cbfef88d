// modelcap eval segmentation: the segmenter and the feature detector against ground truth.
#include <unistd.h>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "modelcap/avatar/avatar.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/evaluation/avatar_eval.hpp"
#include "modelcap/evaluation/segmentation_eval.hpp"

namespace modelcap::cli {
namespace {

struct EvalArgs {
  std::vector<std::string> dirs;
  std::string views;
  int first = 0;
  int frames = -1;
  std::string overlays;
  bool json = false;
  bool check = false;
  bool quiet = false;
};

int runEval(const EvalArgs& a) {
  SegmentationEvalOptions o;
  if (!a.views.empty()) o.views = split(a.views, ',');
  o.firstFrame = a.first;
  o.maxFrames = a.frames;
  o.overlayDir = a.overlays;
  if (a.frames == 0 || a.frames < -1) {
    return fail(str("--frames ", a.frames, ": give a number of frames (1 or more) or -1 for all"));
  }
  if (a.first < 0) return fail(str("--first ", a.first, ": frames count from 0"));
  if (auto s = o.features.validate(); !s.isOk()) return fail(s.message());
  if (auto s = o.segmenter.validate(); !s.isOk()) return fail(s.message());
  std::vector<ViewEvaluation> all;
  const bool tty = isatty(STDERR_FILENO) && !a.quiet;
  for (const auto& dir : a.dirs) {
    auto r = evaluateCapture(dir, o, [&](int done, int total) {
      if (tty) std::fprintf(stderr, "\r%s: %d/%d views", dir.c_str(), done, total);
    });
    if (tty) std::fprintf(stderr, "\n");
    if (!r.isOk()) return fail(r.status().message());
    all.insert(all.end(), r->begin(), r->end());
  }
  if (a.json) {
    std::cout << evaluationJsonLines(all);
  } else {
    std::cout << formatEvaluation(all);
    bool truth = false;
    for (const auto& e : all) truth = truth || e.hasTruth;
    if (!truth) {
      std::cout << "\nNo ground truth masks (DIR/groundtruth/<view>/mask/<frame>.png) in any "
                   "folder: only the detection status is shown.\n";
    }
  }
  if (!a.overlays.empty() && !a.quiet) {
    std::fprintf(stderr, "overlays: %s\n", a.overlays.c_str());
  }
  if (a.check && !evaluationMeetsTargets(all)) {
    std::fprintf(stderr, "modelcap: targets not met (see the Targets table)\n");
    return 3;
  }
  return 0;
}

struct AvatarEvalArgs {
  std::string dir;
  std::string avatar;
  int frame = 0;
  bool json = false;
};

int runAvatarEval(const AvatarEvalArgs& a) {
  auto avatar = readAvatarFile(a.avatar);
  if (!avatar) return fail(avatar.status().message());
  AvatarEvalOptions o;
  o.frame = a.frame;
  auto e = evaluateAvatar(a.dir, *avatar, o);
  if (!e) return fail(e.status().message());
  std::cout << (a.json ? avatarEvaluationJson(*e) : formatAvatarEvaluation(*e));
  return 0;
}

}  // namespace

void addEvalCommand(CLI::App& app, Globals& /*g*/, Runner& run) {
  auto* eval = app.add_subcommand("eval", "Measure pipeline stages against ground truth");
  eval->require_subcommand(1);
  auto a = std::make_shared<EvalArgs>();
  auto* seg = eval->add_subcommand(
      "segmentation",
      "Segment and detect body features in capture folders; print mask IoU, boundary error, "
      "landmark errors and part-label accuracy against DIR/groundtruth");
  seg->add_option("dirs", a->dirs, "Capture folders (docs/capture-folder.md)")
      ->required()
      ->check(CLI::ExistingDirectory);
  seg->add_option("--views", a->views, "Comma-separated views (default: all of the calibration)");
  seg->add_option("--first", a->first, "First frame")->capture_default_str();
  seg->add_option("--frames", a->frames, "Frames to evaluate (-1: all)")->capture_default_str();
  seg->add_option("--overlays", a->overlays,
                  "Write overlay PNGs (parts, border chain, landmarks, limits) into this folder");
  seg->add_flag("--json", a->json, "One JSON object per view and frame instead of tables");
  seg->add_flag("--check", a->check, "Exit 3 when a target is not met");
  seg->add_flag("--quiet", a->quiet, "No progress on stderr");
  seg->callback([a, &run] { run = [a] { return runEval(*a); }; });

  auto av = std::make_shared<AvatarEvalArgs>();
  auto* ava = eval->add_subcommand(
      "avatar",
      "Measure an avatar against a capture folder: projection IoU in every view (used and held "
      "out), and with the studio's ground truth the surface distance, the joint-centre error "
      "and the colour error (PSNR) of the textured avatar");
  ava->add_option("dir", av->dir, "Capture folder (docs/capture-folder.md)")
      ->required()
      ->check(CLI::ExistingDirectory);
  ava->add_option("avatar", av->avatar, "avatar.binpb written by 'modelcap avatar build'")
      ->required()
      ->check(CLI::ExistingFile);
  ava->add_option("--frame", av->frame, "Frame of the folder to compare with")
      ->capture_default_str();
  ava->add_flag("--json", av->json, "One JSON object instead of tables");
  ava->callback([av, &run] { run = [av] { return runAvatarEval(*av); }; });
  addTrackEvalCommand(*eval, run);
}

}  // namespace modelcap::cli
