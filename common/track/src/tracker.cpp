#include "modelcap/track/tracker.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <opencv2/imgproc.hpp>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/body/mesh.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/render/render.hpp"

namespace modelcap {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// A silhouette correspondence: a point of segment `joint` (rest-world coordinates, so it moves
// with the pose), the image direction across the segment's bone at it, and the view.
struct ModelPoint {
  int view = 0;
  int joint = 0;
  Vector3d rest = Vector3d::Zero();
  double side = 1;  // which way from the bone: +1 or -1 along the bone's image normal
};

constexpr double kBorderPx = 2.5;

uint8_t at8(const cv::Mat& m, const Vector2d& p) {
  const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
  if (x < 0 || y < 0 || x >= m.cols || y >= m.rows) return 0;
  return m.at<uint8_t>(y, x);
}

// The person's boundary along the line through `from` in direction `dir`: where the mask
// changes, the nearest within `range` either way (sub-pixel: half-way between the samples).
std::optional<Vector2d> boundaryAlong(const cv::Mat& mask, const Vector2d& from,
                                      const Vector2d& dir, double range) {
  constexpr double kStep = 0.5;
  const bool inside = at8(mask, from) != 0;
  for (double t = kStep; t <= range; t += kStep) {
    for (double s : {t, -t}) {
      const Vector2d a = from + (s - (s > 0 ? kStep : -kStep)) * dir;
      const Vector2d b = from + s * dir;
      const bool ia = at8(mask, a) != 0, ib = at8(mask, b) != 0;
      // Going out (+dir) from inside, or in (-dir) from outside.
      if (inside && s > 0 && ia && !ib) return Vector2d(0.5 * (a + b));
      if (!inside && s < 0 && !ia && ib) return Vector2d(0.5 * (a + b));
    }
  }
  return std::nullopt;
}

}  // namespace

Status TrackerOptions::validate() const {
  if (linesPerBone < 1 || linesPerBone > 100)
    return invalidArgument("tracker linesPerBone must be in 1..100");
  if (!(searchPx > 0 && searchPx < 500))
    return invalidArgument("tracker searchPx must be in (0, 500) pixels");
  if (!(minBonePx >= 0)) return invalidArgument("tracker minBonePx must be >= 0");
  if (maxIterations < 1 || maxIterations > 100)
    return invalidArgument("tracker maxIterations must be in 1..100");
  if (renderEvery < 1) return invalidArgument("tracker renderEvery must be >= 1");
  if (!(convergence > 0)) return invalidArgument("tracker convergence must be > 0");
  if (!(convergencePx >= 0)) return invalidArgument("tracker convergencePx must be >= 0");
  if (!(svdTruncation > 0 && svdTruncation < 1))
    return invalidArgument("tracker svdTruncation must be in (0, 1)");
  if (!(huberPx > 0)) return invalidArgument("tracker huberPx must be > 0");
  if (!(damping >= 0)) return invalidArgument("tracker damping must be >= 0");
  if (!(lostResidualPx > 0)) return invalidArgument("tracker lostResidualPx must be > 0");
  if (dataStride < 1) return invalidArgument("tracker dataStride must be >= 1");
  if (!(dataWeight >= 0)) return invalidArgument("tracker dataWeight must be >= 0");
  if (!(swapTestPx >= 0)) return invalidArgument("tracker swapTestPx must be >= 0");
  if (minCorrespondences < 1) return invalidArgument("tracker minCorrespondences must be >= 1");
  return Status::ok();
}

const char* toString(TrackStatus s) {
  switch (s) {
    case TrackStatus::kTracking:
      return "TRACKING";
    case TrackStatus::kUncertain:
      return "UNCERTAIN";
    case TrackStatus::kLost:
      return "LOST";
  }
  return "?";
}

// Adds the wall time since construction (or the last lap) to a TrackerTimings field.
class Stopwatch {
 public:
  Stopwatch() : t_(std::chrono::steady_clock::now()) {}
  void lap(double* into) {
    const auto now = std::chrono::steady_clock::now();
    *into += std::chrono::duration<double>(now - t_).count();
    t_ = now;
  }

 private:
  std::chrono::steady_clock::time_point t_;
};

struct Tracker::Impl {
  KinematicModel model;
  TriMesh rest;
  RenderMesh renderMesh;
  RenderOptions renderOptions;
  Renderer renderer;
  std::vector<RenderOutput> renders;  // per view
  Pose pose, previous, lastGood;
  bool havePrevious = false;
  // Per joint: the bone's end (another joint or a site), or -1 (no bone).
  std::vector<int> boneChild, boneSite;
  // DOF index pairs exchanged by the swap hypotheses (left, right).
  std::vector<std::pair<int, int>> legPairs, armPairs;

  Impl(const Avatar& a, DofSet dofs) : model(a.skeleton, dofs), rest(a.mesh) {
    renderMesh = toRenderMesh(rest);
    renderMesh.normals.clear();  // geometry only
    renderOptions.shade = false;
    const Skeleton& sk = model.skeleton();
    boneChild.assign(static_cast<size_t>(sk.size()), -1);
    boneSite.assign(static_cast<size_t>(sk.size()), -1);
    for (int j = 0; j < sk.size(); ++j) {
      if (auto c = sk.primaryChild(j)) {
        boneChild[static_cast<size_t>(j)] = *c;
        continue;
      }
      const std::string& n = sk.joint(j).name;
      const char* site = n == "skullbase" ? "skull_tip"
                         : n == "l_wrist" ? "l_hand_tip"
                         : n == "r_wrist" ? "r_hand_tip"
                         : n == "l_ankle" ? "l_forefoot_tip"
                         : n == "r_ankle" ? "r_forefoot_tip"
                                          : nullptr;
      if (site) boneSite[static_cast<size_t>(j)] = *sk.siteIndexOf(site);
    }
    pose = previous = lastGood = model.zeroPose();
    auto pair = [&](const char* dof, std::vector<std::pair<int, int>>* out) {
      const auto l = model.dofIndex(std::string("l_") + dof),
                 r = model.dofIndex(std::string("r_") + dof);
      if (l && r) out->emplace_back(*l, *r);
    };
    for (const char* d : {"hip.flexion", "hip.rotation", "knee.flexion", "ankle.flexion"})
      pair(d, &legPairs);
    for (const char* d : {"shoulder.flexion", "shoulder.rotation", "elbow.flexion"})
      pair(d, &armPairs);
  }

  // The bone of segment j in the current pose: its two ends, world.
  bool bone(const FkResult& fk, int j, Vector3d* a, Vector3d* b) const {
    const Skeleton& sk = model.skeleton();
    if (sk.joint(j).name == "sacroiliac") {
      // The pelvis: from between the hips up to the lumbar joint.
      *a = 0.5 * (fk.jointPosition(model, *sk.indexOf("l_hip")) +
                  fk.jointPosition(model, *sk.indexOf("r_hip")));
      *b = fk.jointPosition(model, *sk.indexOf("vl5"));
      return true;
    }
    *a = fk.jointPosition(model, j);
    if (boneChild[static_cast<size_t>(j)] >= 0) {
      *b = fk.jointPosition(model, boneChild[static_cast<size_t>(j)]);
      return true;
    }
    if (boneSite[static_cast<size_t>(j)] >= 0) {
      *b = fk.sitePosition(model, boneSite[static_cast<size_t>(j)]);
      return true;
    }
    return false;
  }
};

Tracker::Tracker(const Avatar& avatar, const TrackerOptions& options) : options_(options) {
  MC_CHECK(options_.validate().isOk(), options_.validate().message());
  MC_CHECK(avatar.built(), "Tracker: the avatar is FAILED");
  impl_ = std::make_unique<Impl>(avatar, options_.dofs);
}

Tracker::~Tracker() = default;

const KinematicModel& Tracker::model() const {
  return impl_->model;
}

void Tracker::reset() {
  reset(impl_->model.zeroPose());
}

void Tracker::reset(const Pose& pose) {
  impl_->pose = impl_->previous = impl_->lastGood = pose;
  impl_->havePrevious = false;
}

// The person's rim in each view (sampled), with its outward normal.
std::vector<Tracker::DataPoint> Tracker::rimSamples(const std::vector<TrackerView>& views) const {
  std::vector<DataPoint> dataPoints;
  for (size_t v = 0; v < views.size(); ++v) {
    const cv::Mat& m = views[v].mask;
    if (m.empty()) continue;
    cv::Mat smooth;
    m.convertTo(smooth, CV_32F, 1.0 / 255.0);
    cv::GaussianBlur(smooth, smooth, cv::Size(5, 5), 1.2);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(m, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);  // m is not changed
    for (const auto& c : contours) {
      for (size_t k = 0; k < c.size(); k += static_cast<size_t>(options_.dataStride)) {
        const cv::Point q = c[k];
        if (q.x < 2 || q.y < 2 || q.x >= m.cols - 2 || q.y >= m.rows - 2)
          continue;  // cut by the border
        const double gx = smooth.at<float>(q.y, q.x + 1) - smooth.at<float>(q.y, q.x - 1);
        const double gy = smooth.at<float>(q.y + 1, q.x) - smooth.at<float>(q.y - 1, q.x);
        const Vector2d g(gx, gy);
        if (g.norm() < 1e-6) continue;
        // The boundary lies half a pixel outside the rim pixel's centre.
        const Vector2d n = -g.normalized();
        dataPoints.push_back({static_cast<int>(v), Vector2d(q.x, q.y) + 0.5 * n, n});
      }
    }
  }
  return dataPoints;
}

// One Gauss-Newton solve from `start` (see the top of tracker.hpp).
Tracker::Solution Tracker::solve(const std::vector<TrackerView>& views,
                                 const std::vector<DataPoint>& dataPoints, const Pose& start) {
  Impl& I = *impl_;
  const KinematicModel& model = I.model;
  const int P = model.numParams();
  Solution result;
  result.correspondences.assign(views.size(), 0);
  Pose pose = start;
  std::vector<ModelPoint> points;
  // Per data point: the model rim point it pulls (its segment and rest coordinates), or none.
  struct Pull {
    int joint = -1;
    Vector3d rest = Vector3d::Zero();
  };
  std::vector<Pull> pulls(dataPoints.size());
  double residual = 0, cost = 0;
  int used = 0;
  FkResult fk;
  ++timings_.solves;
  for (int it = 0; it < options_.maxIterations; ++it) {
    Stopwatch watch;
    forwardKinematics(model, pose, &fk);
    if (it % options_.renderEvery == 0) {
      // Model projection and its silhouette points, every renderEvery iterations (in between
      // they move with the pose).
      points.clear();
      skinPositions(I.rest, fk.world_T_segment, &I.renderMesh.positions);
      for (auto& p : pulls) p.joint = -1;
      for (size_t v = 0; v < views.size(); ++v) {
        const Camera& cam = views[v].camera;
        if (I.renders.size() < views.size()) I.renders.resize(views.size());
        RenderOutput& out = I.renders[v];  // buffers reused from one render to the next
        ++timings_.renders;
        const bool rendered = I.renderer.render(I.renderMesh, cam, I.renderOptions, &out).isOk();
        watch.lap(&timings_.renderSeconds);
        if (!rendered) continue;
        if (options_.dataToModel) {
          // The model's rim pixels (inside the mask's box), bucketed on a grid of searchPx
          // cells; each data point pulls the nearest of them within searchPx (exact L2: the 3x3
          // cells about it hold every rim pixel that near).
          const cv::Rect box =
              cv::boundingRect(out.mask) & cv::Rect(1, 1, out.mask.cols - 2, out.mask.rows - 2);
          const int cell = std::max(4, static_cast<int>(std::ceil(options_.searchPx)));
          const int gw = out.mask.cols / cell + 1, gh = out.mask.rows / cell + 1;
          std::vector<int> start(static_cast<size_t>(gw * gh + 1), 0);
          std::vector<cv::Point> rim;
          for (int y = box.y; y < box.y + box.height; ++y) {
            const uint8_t* up = out.mask.ptr<uint8_t>(y - 1);
            const uint8_t* row = out.mask.ptr<uint8_t>(y);
            const uint8_t* down = out.mask.ptr<uint8_t>(y + 1);
            for (int x = box.x; x < box.x + box.width; ++x) {
              if (row[x] && (!up[x] || !down[x] || !row[x - 1] || !row[x + 1])) {
                rim.emplace_back(x, y);
                ++start[static_cast<size_t>((y / cell) * gw + x / cell) + 1];
              }
            }
          }
          for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
          std::vector<cv::Point> bucketed(rim.size());
          {
            std::vector<int> fill(start.begin(), start.end() - 1);
            for (const cv::Point& q : rim)
              bucketed[static_cast<size_t>(
                  fill[static_cast<size_t>((q.y / cell) * gw + q.x / cell)]++)] = q;
          }
          const double reach2 = options_.searchPx * options_.searchPx;
          for (size_t k = 0; k < dataPoints.size(); ++k) {
            const DataPoint& dp = dataPoints[k];
            if (dp.view != static_cast<int>(v)) continue;
            const int x = static_cast<int>(std::lround(dp.pixel.x())),
                      y = static_cast<int>(std::lround(dp.pixel.y()));
            if (x < 0 || y < 0 || x >= out.mask.cols || y >= out.mask.rows) continue;
            double best = reach2;
            cv::Point r(-1, -1);
            for (int cy = std::max(0, y / cell - 1); cy <= std::min(gh - 1, y / cell + 1); ++cy) {
              for (int cx = std::max(0, x / cell - 1); cx <= std::min(gw - 1, x / cell + 1); ++cx) {
                const size_t c = static_cast<size_t>(cy * gw + cx);
                for (int i = start[c]; i < start[c + 1]; ++i) {
                  const cv::Point& q = bucketed[static_cast<size_t>(i)];
                  const double d2 = double(q.x - x) * (q.x - x) + double(q.y - y) * (q.y - y);
                  if (d2 < best) {  // ties: the first in scan order
                    best = d2;
                    r = q;
                  }
                }
              }
            }
            if (r.x < 0) continue;
            const int j = out.labels.at<uint8_t>(r.y, r.x);
            const float z = out.depth.at<float>(r.y, r.x);
            if (j <= 0 || j >= model.skeleton().size() || z <= 0) continue;
            const Vector2d xn = cam.pixelToNormalized(Vector2d(r.x, r.y));
            const Vector3d X = cam.toWorld(Vector3d(xn.x() * z, xn.y() * z, z));
            pulls[k].joint = j;
            pulls[k].rest = fk.world_T_segment[static_cast<size_t>(j)].inverse() * X;
          }
          watch.lap(&timings_.modelRimSeconds);
        }
        for (int j = 1; j < model.skeleton().size(); ++j) {
          Vector3d a3, b3;
          if (!I.bone(fk, j, &a3, &b3)) continue;
          const auto pa = cam.project(a3), pb = cam.project(b3);
          if (!pa.inFront || !pb.inFront) continue;
          const Vector2d d = pb.pixel - pa.pixel;
          const double len = d.norm();
          if (len < options_.minBonePx) continue;
          const Vector2d along = d / len, across(-along.y(), along.x());
          for (int k = 0; k < options_.linesPerBone; ++k) {
            const double f = (k + 0.5) / options_.linesPerBone;
            const Vector2d p = pa.pixel + f * d;
            if (at8(out.labels, p) != j) continue;  // the bone is hidden here
            for (double side : {1.0, -1.0}) {
              // Walk out along the line while the segment's own pixels go on.
              Vector2d last = p;
              bool ok = false;
              for (double t = 0.5; t < 200; t += 0.5) {
                const Vector2d q = p + side * t * across;
                const uint8_t l = at8(out.labels, q);
                if (l == j) {
                  last = q;
                  continue;
                }
                ok = at8(out.mask, q) == 0;  // the background: a rim of the silhouette
                break;
              }
              if (!ok) continue;
              const int lx = static_cast<int>(std::lround(last.x())),
                        ly = static_cast<int>(std::lround(last.y()));
              const float z = out.depth.at<float>(ly, lx);
              if (z <= 0) continue;
              const Vector2d xn = cam.pixelToNormalized(last);
              const Vector3d X = cam.toWorld(Vector3d(xn.x() * z, xn.y() * z, z));
              ModelPoint mp;
              mp.view = static_cast<int>(v);
              mp.joint = j;
              mp.rest = fk.world_T_segment[static_cast<size_t>(j)].inverse() * X;
              mp.side = side;
              points.push_back(mp);
            }
          }
        }
        watch.lap(&timings_.linesSeconds);
      }
    }
    watch.lap(&timings_.renderSeconds);  // the skinning

    // Rows: each model point's residual across its bone in its view, to the person's rim.
    std::vector<Eigen::RowVectorXd> rows;
    std::vector<double> rhs, weights;
    std::fill(result.correspondences.begin(), result.correspondences.end(), 0);
    Eigen::MatrixXd J3(3, P);
    double absSum = 0;
    for (const ModelPoint& mp : points) {
      const Camera& cam = views[static_cast<size_t>(mp.view)].camera;
      const Vector3d X = fk.world_T_segment[static_cast<size_t>(mp.joint)] * mp.rest;
      Vector3d a3, b3;
      I.bone(fk, mp.joint, &a3, &b3);
      const auto pr = cam.project(X), pa = cam.project(a3), pb = cam.project(b3);
      if (!pr.inFront || !pa.inFront || !pb.inFront) continue;
      const Vector2d d = pb.pixel - pa.pixel;
      if (d.norm() < 1e-6) continue;
      const Vector2d along = d.normalized();
      const Vector2d n = mp.side * Vector2d(-along.y(), along.x());
      // Near the image's border the silhouette is cut, not outlined: no correspondence there.
      auto nearBorder = [&](const Vector2d& q) {
        return q.x() < kBorderPx || q.y() < kBorderPx || q.x() > cam.width - 1 - kBorderPx ||
               q.y() > cam.height - 1 - kBorderPx;
      };
      if (nearBorder(pr.pixel)) continue;
      const auto target =
          boundaryAlong(views[static_cast<size_t>(mp.view)].mask, pr.pixel, n, options_.searchPx);
      if (!target || nearBorder(*target)) continue;
      const double r = n.dot(*target - pr.pixel);
      // d pixel / d X: the perspective derivative of the camera.
      const Vector3d Xc = cam.toCamera(X);
      Eigen::Matrix<double, 2, 3> dpi;
      dpi << cam.K(0, 0) / Xc.z(), 0, -cam.K(0, 0) * Xc.x() / (Xc.z() * Xc.z()), 0,
          cam.K(1, 1) / Xc.z(), -cam.K(1, 1) * Xc.y() / (Xc.z() * Xc.z());
      pointJacobian(model, fk, mp.joint, X, J3);
      const Eigen::RowVectorXd row = n.transpose() * dpi * cam.R * J3;
      const double w = std::abs(r) <= options_.huberPx ? 1.0 : options_.huberPx / std::abs(r);
      rows.push_back(row);
      rhs.push_back(r);
      weights.push_back(w);
      absSum += std::abs(r);
      ++result.correspondences[static_cast<size_t>(mp.view)];
    }
    int unexplained = 0;
    for (size_t k = 0; k < dataPoints.size(); ++k) {
      const Pull& pl = pulls[k];
      ++unexplained;  // until it pulls
      if (pl.joint < 0) continue;
      const DataPoint& dp = dataPoints[k];
      const Camera& cam = views[static_cast<size_t>(dp.view)].camera;
      const Vector3d X = fk.world_T_segment[static_cast<size_t>(pl.joint)] * pl.rest;
      const auto pr = cam.project(X);
      if (!pr.inFront) continue;
      const double r = dp.normal.dot(dp.pixel - pr.pixel);
      if (std::abs(r) > options_.searchPx) continue;
      --unexplained;
      const Vector3d Xc = cam.toCamera(X);
      Eigen::Matrix<double, 2, 3> dpi;
      dpi << cam.K(0, 0) / Xc.z(), 0, -cam.K(0, 0) * Xc.x() / (Xc.z() * Xc.z()), 0,
          cam.K(1, 1) / Xc.z(), -cam.K(1, 1) * Xc.y() / (Xc.z() * Xc.z());
      pointJacobian(model, fk, pl.joint, X, J3);
      rows.push_back(dp.normal.transpose() * dpi * cam.R * J3);
      rhs.push_back(r);
      weights.push_back(options_.dataWeight *
                        (std::abs(r) <= options_.huberPx ? 1.0 : options_.huberPx / std::abs(r)));
      absSum += std::abs(r);
      ++result.correspondences[static_cast<size_t>(dp.view)];
    }
    used = static_cast<int>(rows.size());
    residual = used ? absSum / used : 0;
    cost = used + unexplained ? (absSum + options_.searchPx * unexplained) / (used + unexplained)
                              : options_.searchPx;
    watch.lap(&timings_.rowsSeconds);
    result.iterations = it + 1;
    if (used < options_.minCorrespondences) break;
    // Solve the weighted rows by SVD, columns scaled to unit norm (metres and radians mix),
    // small singular values dropped.
    Eigen::MatrixXd A(used, P);
    Eigen::VectorXd b(used);
    for (int i = 0; i < used; ++i) {
      const double sw = std::sqrt(weights[static_cast<size_t>(i)]);
      A.row(i) = sw * rows[static_cast<size_t>(i)];
      b(i) = sw * rhs[static_cast<size_t>(i)];
    }
    Eigen::VectorXd scale(P);
    for (int c = 0; c < P; ++c) {
      const double nrm = A.col(c).norm();
      scale(c) = nrm > 1e-12 ? 1.0 / nrm : 0.0;
      A.col(c) *= scale(c);
    }
    // A = U S V^T: V and S^2 are the eigenvectors and eigenvalues of the small symmetric A^T A
    // (P x P), so the truncated, damped solution V diag(1 / (s^2 + lambda s0^2)) V^T A^T b is
    // had without the tall U (P is 27 or 47; the rows are thousands).
    const Eigen::MatrixXd AtA = A.transpose() * A;
    const Eigen::VectorXd Atb = A.transpose() * b;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(AtA);
    const Eigen::VectorXd s2 = eig.eigenvalues().cwiseMax(0.0);  // ascending
    const double s0sq = s2.size() ? s2(s2.size() - 1) : 0;
    const double cut = s0sq * options_.svdTruncation * options_.svdTruncation;
    Eigen::VectorXd vb = eig.eigenvectors().transpose() * Atb;
    for (int k = 0; k < s2.size(); ++k) {
      vb(k) = s2(k) > cut && s2(k) > 0 ? vb(k) / (s2(k) + options_.damping * s0sq) : 0.0;
    }
    const Eigen::VectorXd phi = (eig.eigenvectors() * vb).cwiseProduct(scale);
    pose = model.applyUpdate(pose, phi, true);
    // Converged when the update is tiny, or moves the correspondences by less than
    // convergencePx (RMS, pixels: what the images can tell).
    double moved2 = 0;
    for (int i = 0; i < used; ++i) {
      const double m = rows[static_cast<size_t>(i)].dot(phi);
      moved2 += m * m;
    }
    watch.lap(&timings_.svdSeconds);
    if (phi.norm() < options_.convergence ||
        std::sqrt(moved2 / std::max(used, 1)) < options_.convergencePx)
      break;
  }
  result.pose = pose;
  result.residualPx = residual;
  result.cost = cost;
  result.used = used;
  return result;
}

TrackResult Tracker::track(const std::vector<TrackerView>& views) {
  Impl& I = *impl_;
  const KinematicModel& model = I.model;
  TrackResult result;
  result.correspondences.assign(views.size(), 0);
  // The result's status, reason and pose, with the pose's joint centres.
  auto finish = [&](TrackStatus status, std::string reason, const Pose& pose) {
    result.status = status;
    result.reason = std::move(reason);
    result.pose = pose;
    FkResult fk;
    forwardKinematics(model, pose, &fk);
    for (int j = 0; j < model.skeleton().size(); ++j)
      result.joints.push_back(fk.jointPosition(model, j));
  };
  // Nothing to fit (no views, or a view whose mask is not its camera's image: a caller's
  // mistake): LOST with the reason, the last good pose held.
  auto held = [&](std::string reason) {
    finish(TrackStatus::kLost, std::move(reason), I.lastGood);
    return result;
  };
  if (views.empty()) return held("no views given");
  for (const auto& v : views) {
    if (v.mask.type() != CV_8U || v.mask.cols != v.camera.width || v.mask.rows != v.camera.height)
      return held(str("view '", v.camera.name, "': the mask is ", v.mask.cols, "x", v.mask.rows,
                      " (type ", v.mask.type(), "), not the camera's ", v.camera.width, "x",
                      v.camera.height, " CV_8U"));
  }

  // The start: the last pose, or its constant-velocity prediction.
  Pose start = I.lastGood;
  if (options_.constantVelocity && I.havePrevious) {
    // The body's own velocity: the angles, and the root's centre and orientation (about the
    // centre, not the world origin, so a small turn does not extrapolate into a slide).
    const double k = options_.velocityGain;
    start.angles = I.lastGood.angles + k * (I.lastGood.angles - I.previous.angles);
    const Vector3d c0 = model.skeleton().joint(0).center;
    const Vector3d pLast = I.lastGood.root * c0, pPrev = I.previous.root * c0;
    const Eigen::Matrix3d dR = I.lastGood.root.R * I.previous.root.R.transpose();
    const Eigen::Matrix3d R = expSO3(k * logSO3(dR)) * I.lastGood.root.R;
    const Vector3d p = pLast + k * (pLast - pPrev);
    start.root = SE3(R, p - R * c0);
    model.clamp(&start);
  }
  Stopwatch total, watch;
  ++timings_.frameSets;
  const std::vector<DataPoint> dataPoints =
      options_.dataToModel ? rimSamples(views) : std::vector<DataPoint>{};
  watch.lap(&timings_.rimSeconds);
  Solution best = solve(views, dataPoints, start);
  // Silhouettes do not tell which leg (or arm) is in front: the left/right swap of a limb
  // pair looks the same from the side; and a limb lost inside the body's silhouette has no
  // rim to pull it out. When the fit is loose, other starts are solved too: the legs' (then
  // the arms') swing exchanged, and each arm given the other's angles (a lost arm moves with
  // the other more often than not); the best fit of the whole (cost) is kept.
  if (options_.swapHypotheses && best.used >= options_.minCorrespondences &&
      best.cost > options_.swapTestPx) {
    std::vector<Pose> starts;
    for (const auto& pairs : {I.legPairs, I.armPairs}) {
      Pose swapped = start;
      for (const auto& [l, r] : pairs) std::swap(swapped.angles[l], swapped.angles[r]);
      starts.push_back(swapped);
    }
    Pose leftLikeRight = start, rightLikeLeft = start;
    for (const auto& [l, r] : I.armPairs) {
      leftLikeRight.angles[l] = start.angles[r];
      rightLikeLeft.angles[r] = start.angles[l];
    }
    starts.push_back(leftLikeRight);
    starts.push_back(rightLikeLeft);
    for (const Pose& s : starts) {
      Solution other = solve(views, dataPoints, s);
      if (other.used >= options_.minCorrespondences && other.cost < best.cost)
        best = std::move(other);
    }
  }
  Pose pose = best.pose;
  const double residual = best.residualPx;
  const int used = best.used;
  result.iterations = best.iterations;
  result.correspondences = best.correspondences;
  result.residualPx = residual;
  if (used < options_.minCorrespondences) {
    finish(TrackStatus::kLost,
           str("only ", used, " silhouette correspondences (", options_.minCorrespondences,
               " needed): is the person in view?"),
           I.lastGood);
  } else if (residual > options_.lostResidualPx) {
    finish(TrackStatus::kLost,
           str("the fit broke down (mean residual ", std::lround(residual * 10) / 10.0,
               " px): the motion was too fast or the silhouettes are wrong"),
           I.lastGood);
  } else {
    const bool loose = residual > 0.5 * options_.lostResidualPx;
    finish(loose ? TrackStatus::kUncertain : TrackStatus::kTracking,
           loose ? "the fit is loose (a fast motion?)" : "ok", pose);
    I.previous = I.lastGood;
    I.lastGood = pose;
    I.havePrevious = true;
  }
  total.lap(&timings_.totalSeconds);
  return result;
}

}  // namespace modelcap
