// The paper's 2D-to-2D mapping (section 2.3, eq. 2-3): per view and per body part, an affine
// map from the model image I^M to the person's image I^D, made of a scale and translation
// along the part's axis (s_u, t_u, from the part's limits) and, per slice across the axis, a
// scale and translation across it (s_v(u), t_v(u), from the slice's limits in both images).
//
// Slices: the trunk parts and the legs are sliced along image rows, as in the paper (u is
// the row, v the column). The arms of the capture pose lie at about 40 degrees in front and
// back views, so there they are sliced across the limb's own axis (the principal axis of the
// arm's pixels, pointing from the shoulder to the hand), in side views along rows.
// Axial limits: head [head top, neck], shoulders [neck, armpits], torso [armpits, crotch],
// legs [crotch, soles] (BodyFeatures' limits, which side views take from the front view),
// arms in front and back views the extent of their pixels along the axis; in side views the
// near arm lies on the body and its label is the front view's arm carried over, so its rows
// map as the whole body's do [head top, soles] (and the builder takes only its depth).
// Several runs on one slice: a slice's limits are the outermost pixels of the part on it, so
// a torso slice in a side view that the near arm cuts in two still spans chest to back, and a
// hand's fingers count as one run with the gaps between them.
// Slices without pixels of the part are interpolated across gaps of up to `maxGapPx`;
// beyond that (or past the part's ends by more than `maxGapPx`) the map has no answer there.
//
// Both images are labelled by the same feature detector (the model's from its rendered
// mask), so every limit has the same definition on both sides.
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "modelcap/core/status.hpp"
#include "modelcap/features/features.hpp"

namespace modelcap {

// The slices of one part in one image.
struct PartSlices {
  bool present = false;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // pixel where s = 0, b = 0
  Eigen::Vector2d axis = Eigen::Vector2d(0, 1);      // unit, along the part (s)
  Eigen::Vector2d across = Eigen::Vector2d(1, 0);    // unit, across it (b)
  double sMin = 0, sMax = 0;                         // the part's axial limits
  // Per slice k (at s = s0 + k, one pixel apart): the outer limits [lo, hi] across the axis
  // (pixel-edge positions), valid only where `valid` is set.
  double s0 = 0;
  std::vector<double> lo, hi;
  std::vector<uint8_t> valid;

  // The limits [lo, hi] at axial position s (linear between slices); nullopt off the part.
  std::optional<std::pair<double, double>> limitsAt(double s) const;
  double axial(const Eigen::Vector2d& pixel) const { return (pixel - origin).dot(axis); }
  double lateral(const Eigen::Vector2d& pixel) const { return (pixel - origin).dot(across); }
};

struct PartMapOptions {
  int maxGapPx = 3;           // slices without pixels bridged by interpolation, at most
  double smoothSigma = 1.0;   // Gaussian smoothing of the slice limits along the axis, slices
  double lateralStep = 0.25;  // sampling step across a rotated slice, pixels
  // A slice narrower than this in the model maps by translation alone (s_v = 1), pixels.
  double minWidthPx = 1.0;
  // A model pixel further than this outside its part's slice (a hidden vertex whose own part
  // does not reach its pixel) has no answer, pixels: the map is not extrapolated.
  double maxOutsidePx = 2.0;
  // A side view's near arm whose label spans fewer rows than this share of the model's arm
  // (scaled to the person) is not used: the detector could not lay it along the body.
  double minSideArmCoverage = 0.6;

  Status validate() const;
};

// One part's map from model to data pixels.
struct PartMap {
  BodyPart part = BodyPart::kNone;
  PartSlices model, data;
  double maxOutsidePx = 2.0;
  double minWidthPx = 1.0;
  bool valid() const { return model.present && data.present; }
  // Eq. 2-3: the data pixel of a model pixel of this part; nullopt where either image has no
  // slice of the part.
  std::optional<Eigen::Vector2d> map(const Eigen::Vector2d& modelPixel) const;
};

// All parts of one view, indexed by BodyPart.
struct ViewPartMaps {
  ViewRole role = ViewRole::kFront;
  std::array<PartMap, kBodyPartCount> parts{};
  const PartMap& operator[](BodyPart p) const { return parts[static_cast<size_t>(p)]; }
};

// Slices of `part` in a BodyPart label image, with the axial limits from `limits` (trunk
// parts and legs) or from the pixels (arms). `sliceAcrossAxis` for arms in front/back views.
PartSlices slicePart(const cv::Mat& labels, BodyPart part, const PartLimits& limits,
                     bool sliceAcrossAxis, const PartMapOptions& options = {});

// The maps of every part of a view from the model's and the person's features. Parts that
// a side view does not label (the far arm and leg) are left invalid there.
ViewPartMaps buildViewPartMaps(const ViewFeatures& model, const ViewFeatures& data,
                               const PartMapOptions& options = {});

}  // namespace modelcap
