// The tracker (paper section 3): the person's motion from silhouettes by the twist /
// exponential-map kinematic chain and least-squares inverse kinematics solved by SVD.
//
// Per frame set, from the pose of the last one (or its constant-velocity prediction):
//  1. Model projection: the avatar skinned to the current pose is rendered in every view
//     (mask, segment labels, depth).
//  2. Correspondences (§3.3, Fig. 6): per body segment, lines across its projected bone at
//     `linesPerBone` places; on each line, each way from the bone, the model silhouette's
//     boundary point, where the segment's own pixels end on the background (a line that runs
//     into another part ends there: that rim is not the silhouette's, it is occluded or an
//     inner edge, and is left out). The boundary pixel is back-projected through the depth
//     buffer to the 3D point on the segment. Along the same line the nearest boundary of the
//     person's silhouette in the new images, within `searchPx`, is its match; none: left out.
//  3. Solve (eq. 15-17): one row per correspondence, the residual along the line (the
//     silhouette only tells the distance across its boundary), the exact perspective
//     derivative of the camera times the point's twist Jacobian (kinematics.hpp) over
//     phi = [d xi (6), d theta (DOFs)]. Rows of every view are stacked, weighted (Huber), and
//     solved by SVD with singular values below `svdTruncation` of the largest dropped (the
//     paper's reason: degeneracies of the measurements and the chain). The update is applied
//     to the pose (g0 <- exp(d xi) g0, theta += d theta, clamped to the joint limits) and the
//     whole is iterated (Gauss-Newton, correspondences found again) until the update is
//     below `convergence` or `maxIterations`.
//  Beyond the paper: any number of views; z-buffer visibility; a constant-velocity motion
//  prior; robust weights; LOST when the person is gone or the residual explodes, and
//  recovery from the last good pose when they come back.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "modelcap/avatar/avatar.hpp"
#include "modelcap/body/kinematics.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

struct TrackerOptions {
  DofSet dofs = DofSet::kPaper21;
  int linesPerBone = 8;  // lines across each projected bone (Fig. 6's grid)
  double searchPx = 25;  // how far along a line the person's boundary is looked for
  double minBonePx = 6;  // bones shorter than this in a view give no lines there
  // Beyond the paper: the person's rim pulls the model's nearest rim point too (every
  // dataStride-th pixel of its outline, weight dataWeight against a model point's), so a part
  // the model does not cover yet is reached.
  bool dataToModel = true;
  int dataStride = 3;
  double dataWeight = 1.0;
  // Silhouettes do not tell which leg is in front: when the fit's mean residual is above
  // swapTestPx, the start with the two legs' (then the two arms') swing exchanged is solved
  // too, and the better fit kept.
  bool swapHypotheses = true;
  double swapTestPx = 0.8;
  int maxIterations = 9;  // Gauss-Newton steps per frame set
  // The model is rendered again and its silhouette points found again every this many
  // iterations (in between the points move with the pose).
  int renderEvery = 3;
  double convergence = 1e-3;     // stop when |d phi| (radians and metres) is below this
  double convergencePx = 0.1;    // or when it moves the correspondences less (RMS, pixels)
  double svdTruncation = 1e-3;   // singular values below this fraction of the largest dropped
  double huberPx = 2.0;          // robust weights: 1 within, huber/|r| beyond
  double damping = 1e-3;         // a little Levenberg damping on the normal equations' scale
  bool constantVelocity = true;  // predict each frame from the last two
  double velocityGain = 0.8;     // of the last frame's change carried into the prediction
  // LOST: the mean |residual| above this (pixels) after solving, or fewer correspondences
  // than `minCorrespondences` in all views.
  double lostResidualPx = 6.0;
  int minCorrespondences = 40;

  Status validate() const;
};

enum class TrackStatus { kTracking, kUncertain, kLost };
const char* toString(TrackStatus status);

// One view of a frame set.
struct TrackerView {
  Camera camera;
  cv::Mat mask;  // CV_8U person silhouette (the segmenter's)
};

struct TrackResult {
  Pose pose;
  TrackStatus status = TrackStatus::kLost;
  std::string reason = "ok";
  double residualPx = 0;  // mean |residual| of the correspondences used, after solving
  int iterations = 0;
  std::vector<int> correspondences;     // per view, at the last iteration
  std::vector<Eigen::Vector3d> joints;  // joint centres, world metres
};

// Where a tracker's time goes (wall seconds, summed over every track() call since the last
// resetTimings()): for benchmarks and `modelcap track`; the output never depends on it.
struct TrackerTimings {
  int frameSets = 0, solves = 0, renders = 0;
  double rimSeconds = 0;       // the person's rim samples (each frame set)
  double renderSeconds = 0;    // skinning and rendering the model in every view
  double modelRimSeconds = 0;  // the model's rim and its nearest-rim map (data-to-model)
  double linesSeconds = 0;     // the lines across the bones and their model rim points
  double rowsSeconds = 0;      // the correspondences on the person's silhouette and their rows
  double svdSeconds = 0;       // the SVD solve and the update
  double totalSeconds = 0;
};

class Tracker {
 public:
  // Tracks `avatar` (its skeleton, mesh and skin weights) with the options' DOF set. The first
  // frame set starts from the avatar's rest pose: the capture pose it was built in.
  Tracker(const Avatar& avatar, const TrackerOptions& options = {});
  ~Tracker();
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;

  const KinematicModel& model() const;
  const TrackerOptions& options() const { return options_; }

  // Starts again from `pose` (default: the rest pose).
  void reset();
  void reset(const Pose& pose);

  // The pose of the next frame set. Never fails: a frame it cannot fit is LOST (and the last
  // good pose is kept for the next one).
  TrackResult track(const std::vector<TrackerView>& views);

  const TrackerTimings& timings() const { return timings_; }
  void resetTimings() { timings_ = {}; }

 private:
  struct Impl;
  struct DataPoint {
    int view = 0;
    Eigen::Vector2d pixel, normal;  // a sample of the person's rim and its outward normal
  };
  struct Solution {
    Pose pose;
    double residualPx = 0;
    // The truncated-L1 fit of the whole: every correspondence's |residual| and searchPx for
    // every rim sample of the person the model leaves unexplained (a limb the model lost), per
    // row; what hypotheses are compared by.
    double cost = 0;
    int used = 0;
    int iterations = 0;
    std::vector<int> correspondences;
  };
  std::vector<DataPoint> rimSamples(const std::vector<TrackerView>& views) const;
  Solution solve(const std::vector<TrackerView>& views, const std::vector<DataPoint>& dataPoints,
                 const Pose& start);

  TrackerOptions options_;
  std::unique_ptr<Impl> impl_;
  TrackerTimings timings_;
};

}  // namespace modelcap
