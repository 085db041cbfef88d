// `modelcap eval avatar`: an avatar measured against a capture folder, in the views it was
// built from and in those it was not (held out):
//   - projection IoU per view: the avatar's silhouette against the true mask
//     (groundtruth/<view>/mask), or, without one, against the segmenter's silhouette;
//   - with the studio's ground truth (groundtruth/subject.obj, skeleton.json): the surface
//     distance both ways (avatar -> subject, subject -> avatar; mean and p95, mm) and the
//     joint-centre error (mm, per joint and mean);
//   - the colour error: the textured avatar rendered as its cameras saw it (lit by the
//     avatar's estimated lighting, or unlit) at each view against the image, PSNR in dB inside
//     the true mask and inside its interior (the mask eroded by `rimPx`): at the rim the lens
//     blur and the backdrop's spill mix the screen into the image, so that even the true
//     subject rendered perfectly scores only about 24 dB over the whole mask with the
//     studio's realism; the interior measures the texture.
// Layers that are missing are skipped with a note, so a folder with only masks, or only
// images, still gets its IoU.
#pragma once

#include <string>
#include <vector>

#include "modelcap/avatar/avatar.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/segment/segmenter.hpp"

namespace modelcap {

struct AvatarViewEvaluation {
  std::string view;
  std::string role;   // orthogonal role or "" (held-out diagonal views)
  bool used = false;  // the avatar was built from it
  double iou = 0;
  bool iouAgainstTruth = false;  // true mask; false: the segmenter's silhouette
  bool hasPsnr = false;
  double psnrDb = 0;          // inside the true mask
  double interiorPsnrDb = 0;  // inside the true mask eroded by AvatarEvalOptions::rimPx
};

struct AvatarEvaluation {
  std::string capture;  // folder name
  AvatarStatus status = AvatarStatus::kFailed;
  std::vector<AvatarViewEvaluation> views;
  bool hasSurface = false;
  double avatarToTruthMeanMm = 0, avatarToTruthP95Mm = 0;
  double truthToAvatarMeanMm = 0, truthToAvatarP95Mm = 0;
  bool hasJoints = false;
  std::vector<std::pair<std::string, double>> jointErrorMm;  // skeleton order
  double jointMeanMm = 0;
  std::vector<std::string> notes;  // what was skipped and why

  // Means over the used and the held-out views (IoU, PSNR where measured).
  double meanIou(bool used) const;
  double worstIou(bool used) const;
  double meanPsnr(bool used, bool interior = false) const;
};

struct AvatarEvalOptions {
  int frame = 0;  // the frame whose masks and images are compared
  int surfaceSamples = 20000;
  int rimPx = 2;               // the rim left out of the interior PSNR
  SegmenterOptions segmenter;  // for views without a true mask
};

Result<AvatarEvaluation> evaluateAvatar(const std::string& captureDir, const Avatar& avatar,
                                        const AvatarEvalOptions& options = {});

// The table `modelcap eval avatar` prints, and one JSON object (--json).
std::string formatAvatarEvaluation(const AvatarEvaluation& e);
std::string avatarEvaluationJson(const AvatarEvaluation& e);

}  // namespace modelcap
