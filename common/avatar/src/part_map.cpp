#include "modelcap/avatar/part_map.hpp"

#include <algorithm>
#include <cmath>

namespace modelcap {
namespace {

bool isArm(BodyPart p) {
  return p == BodyPart::kLeftArm || p == BodyPart::kRightArm;
}

// The axial limits of a trunk part or leg from the view's limit rows.
std::pair<double, double> rowLimits(BodyPart part, const PartLimits& l) {
  switch (part) {
    case BodyPart::kHead:
      return {l.headTopY, l.neckY};
    case BodyPart::kShoulders:
      return {l.neckY, l.armpitY};
    case BodyPart::kTorso:
      return {l.armpitY, l.crotchY};
    default:
      return {l.crotchY, l.soleY};
  }
}

// Fills gaps of up to maxGap invalid slices by linear interpolation, then smooths lo/hi with
// a Gaussian over the valid slices (normalised convolution, so the ends do not shrink).
void fillAndSmooth(PartSlices* p, const PartMapOptions& o) {
  const int n = static_cast<int>(p->valid.size());
  int last = -1;
  for (int k = 0; k < n; ++k) {
    if (!p->valid[static_cast<size_t>(k)]) continue;
    if (last >= 0 && k - last > 1 && k - last - 1 <= o.maxGapPx) {
      for (int g = last + 1; g < k; ++g) {
        const double f = static_cast<double>(g - last) / (k - last);
        const size_t a = static_cast<size_t>(last), b = static_cast<size_t>(k);
        p->lo[static_cast<size_t>(g)] = p->lo[a] + f * (p->lo[b] - p->lo[a]);
        p->hi[static_cast<size_t>(g)] = p->hi[a] + f * (p->hi[b] - p->hi[a]);
        p->valid[static_cast<size_t>(g)] = 1;
      }
    }
    last = k;
  }
  if (o.smoothSigma <= 0) return;
  const int r = static_cast<int>(std::ceil(3 * o.smoothSigma));
  std::vector<double> w(static_cast<size_t>(2 * r + 1));
  for (int d = -r; d <= r; ++d) {
    w[static_cast<size_t>(d + r)] = std::exp(-0.5 * d * d / (o.smoothSigma * o.smoothSigma));
  }
  std::vector<double> lo(p->lo.size()), hi(p->hi.size());
  for (int k = 0; k < n; ++k) {
    if (!p->valid[static_cast<size_t>(k)]) continue;
    double sw = 0, sl = 0, sh = 0;
    for (int d = -r; d <= r; ++d) {
      const int j = k + d;
      if (j < 0 || j >= n || !p->valid[static_cast<size_t>(j)]) continue;
      const double wj = w[static_cast<size_t>(d + r)];
      sw += wj;
      sl += wj * p->lo[static_cast<size_t>(j)];
      sh += wj * p->hi[static_cast<size_t>(j)];
    }
    lo[static_cast<size_t>(k)] = sl / sw;
    hi[static_cast<size_t>(k)] = sh / sw;
  }
  for (int k = 0; k < n; ++k) {
    if (!p->valid[static_cast<size_t>(k)]) continue;
    p->lo[static_cast<size_t>(k)] = lo[static_cast<size_t>(k)];
    p->hi[static_cast<size_t>(k)] = hi[static_cast<size_t>(k)];
  }
}

}  // namespace

Status PartMapOptions::validate() const {
  if (maxGapPx < 0) return invalidArgument("part map maxGapPx must be >= 0");
  if (!(smoothSigma >= 0 && smoothSigma <= 20))
    return invalidArgument("part map smoothSigma must be in [0, 20]");
  if (!(lateralStep >= 0.05 && lateralStep <= 1))
    return invalidArgument("part map lateralStep must be in [0.05, 1] pixels");
  if (!(minWidthPx > 0)) return invalidArgument("part map minWidthPx must be > 0");
  if (!(maxOutsidePx >= 0)) return invalidArgument("part map maxOutsidePx must be >= 0");
  if (!(minSideArmCoverage >= 0 && minSideArmCoverage <= 1)) {
    return invalidArgument("part map minSideArmCoverage must be in [0, 1]");
  }
  return Status::ok();
}

std::optional<std::pair<double, double>> PartSlices::limitsAt(double s) const {
  const int n = static_cast<int>(valid.size());
  if (!present || n == 0 || !std::isfinite(s)) return std::nullopt;
  double k = s - s0;
  if (k < -0.5 || k > n - 0.5) return std::nullopt;
  k = std::clamp(k, 0.0, static_cast<double>(n - 1));
  const int k0 = static_cast<int>(std::floor(k));
  const int k1 = std::min(k0 + 1, n - 1);
  const bool v0 = valid[static_cast<size_t>(k0)], v1 = valid[static_cast<size_t>(k1)];
  if (!v0 && !v1) return std::nullopt;
  if (!v0) return std::make_pair(lo[static_cast<size_t>(k1)], hi[static_cast<size_t>(k1)]);
  if (!v1) return std::make_pair(lo[static_cast<size_t>(k0)], hi[static_cast<size_t>(k0)]);
  const double f = k - k0;
  return std::make_pair(lo[static_cast<size_t>(k0)] * (1 - f) + lo[static_cast<size_t>(k1)] * f,
                        hi[static_cast<size_t>(k0)] * (1 - f) + hi[static_cast<size_t>(k1)] * f);
}

PartSlices slicePart(const cv::Mat& labels, BodyPart part, const PartLimits& limits,
                     bool sliceAcrossAxis, const PartMapOptions& o) {
  PartSlices p;
  if (labels.empty() || labels.type() != CV_8U) return p;
  const uint8_t want = static_cast<uint8_t>(part);
  // The part's pixels: count and row extent.
  int count0 = 0, rowMin = labels.rows, rowMax = -1;
  for (int y = 0; y < labels.rows; ++y) {
    const uint8_t* l = labels.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (l[x] != want) continue;
      ++count0;
      rowMin = std::min(rowMin, y);
      rowMax = std::max(rowMax, y);
    }
  }
  if (count0 < 4) return p;
  p.present = true;

  if (!sliceAcrossAxis) {
    // Rows: s = row, b = column.
    p.origin = Eigen::Vector2d::Zero();
    p.axis = Eigen::Vector2d(0, 1);
    p.across = Eigen::Vector2d(1, 0);
    p.s0 = rowMin;
    const size_t count = static_cast<size_t>(rowMax - rowMin + 1);
    p.lo.assign(count, 0);
    p.hi.assign(count, 0);
    p.valid.assign(count, 0);
    for (int y = rowMin; y <= rowMax; ++y) {
      const uint8_t* l = labels.ptr<uint8_t>(y);
      int a = -1, b = -1;
      for (int x = 0; x < labels.cols; ++x) {
        if (l[x] != want) continue;
        if (a < 0) a = x;
        b = x;
      }
      if (a < 0) continue;
      const size_t k = static_cast<size_t>(y - rowMin);
      p.lo[k] = a - 0.5;
      p.hi[k] = b + 0.5;
      p.valid[k] = 1;
    }
    if (isArm(part)) {
      // A side view's near arm lies on the body: its label is the front view's arm carried
      // over, not a measure of its length. Its rows map as the whole body's do.
      p.sMin = limits.headTopY;
      p.sMax = limits.soleY;
    } else {
      std::tie(p.sMin, p.sMax) = rowLimits(part, limits);
    }
    fillAndSmooth(&p, o);
    return p;
  }

  // Across the principal axis of the part's pixels, oriented away from the body's column
  // (from the shoulder towards the hand): the arm's centroid against the mean column of the
  // other parts of the person.
  cv::Point2d c;
  const cv::Point2d a =
      partAxis(labels, part, cv::Point2d(1, 0), cv::Rect(0, 0, labels.cols, labels.rows), &c);
  if (count0 < 10) c = cv::Point2d(labels.cols / 2.0, labels.rows / 2.0);
  const Eigen::Vector2d centroid(c.x, c.y);
  Eigen::Vector2d axis(a.x, a.y);
  {
    double pc = 0, pn = 0;
    for (int y = 0; y < labels.rows; y += 2) {
      const uint8_t* l = labels.ptr<uint8_t>(y);
      for (int x = 0; x < labels.cols; x += 2) {
        if (l[x] != 0 && l[x] != want && !isArm(static_cast<BodyPart>(l[x]))) {
          pc += x;
          pn += 1;
        }
      }
    }
    const double bodyX = pn > 0 ? pc / pn : labels.cols / 2.0;
    const Eigen::Vector2d out(centroid.x() - bodyX, 0.0);
    if (axis.dot(out) < 0 || (std::abs(axis.dot(out)) < 1e-9 && axis.y() < 0)) axis = -axis;
  }
  p.axis = axis;
  p.across = Eigen::Vector2d(-axis.y(), axis.x());
  p.origin = centroid;
  double sLo = 1e300, sHi = -1e300, bLo = 1e300, bHi = -1e300;
  for (int y = 0; y < labels.rows; ++y) {
    const uint8_t* l = labels.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (l[x] != want) continue;
      const Eigen::Vector2d d = Eigen::Vector2d(x, y) - centroid;
      const double s = d.dot(p.axis), b = d.dot(p.across);
      sLo = std::min(sLo, s);
      sHi = std::max(sHi, s);
      bLo = std::min(bLo, b);
      bHi = std::max(bHi, b);
    }
  }
  // A pixel reaches half its diagonal beyond its centre along any direction, at most.
  const double halfPixel = 0.5 * (std::abs(p.axis.x()) + std::abs(p.axis.y()));
  p.sMin = sLo - halfPixel;
  p.sMax = sHi + halfPixel;
  p.s0 = std::floor(sLo);
  const int count = static_cast<int>(std::ceil(sHi) - p.s0) + 1;
  p.lo.assign(static_cast<size_t>(count), 0);
  p.hi.assign(static_cast<size_t>(count), 0);
  p.valid.assign(static_cast<size_t>(count), 0);
  const double step = o.lateralStep;
  const double b0 = bLo - 2, b1 = bHi + 2;
  for (int k = 0; k < count; ++k) {
    const double s = p.s0 + k;
    double first = 1e300, last = -1e300;
    for (double b = b0; b <= b1; b += step) {
      const Eigen::Vector2d q = centroid + s * p.axis + b * p.across;
      const int x = static_cast<int>(std::lround(q.x())), y = static_cast<int>(std::lround(q.y()));
      if (x < 0 || y < 0 || x >= labels.cols || y >= labels.rows) continue;
      if (labels.at<uint8_t>(y, x) != want) continue;
      first = std::min(first, b);
      last = std::max(last, b);
    }
    if (first > last) continue;
    p.lo[static_cast<size_t>(k)] = first - 0.5 * step;
    p.hi[static_cast<size_t>(k)] = last + 0.5 * step;
    p.valid[static_cast<size_t>(k)] = 1;
  }
  fillAndSmooth(&p, o);
  return p;
}

std::optional<Eigen::Vector2d> PartMap::map(const Eigen::Vector2d& pm) const {
  if (!valid() || !pm.allFinite()) return std::nullopt;
  const double lenM = model.sMax - model.sMin, lenD = data.sMax - data.sMin;
  if (!(lenM >= 1.0) || !(lenD >= 1.0)) return std::nullopt;  // also NaN limits
  const double sM = model.axial(pm);
  const double sD = data.sMin + (sM - model.sMin) * (lenD / lenM);  // s_u, t_u
  const auto limM = model.limitsAt(sM);
  const auto limD = data.limitsAt(sD);
  if (!limM || !limD) return std::nullopt;
  const double bM = model.lateral(pm);
  if (bM < limM->first - maxOutsidePx || bM > limM->second + maxOutsidePx) return std::nullopt;
  const double wM = limM->second - limM->first, wD = limD->second - limD->first;
  double bD;
  if (wM < minWidthPx || wD <= 0) {
    bD = 0.5 * (limD->first + limD->second) + bM - 0.5 * (limM->first + limM->second);
  } else {
    bD = limD->first + (bM - limM->first) * (wD / wM);  // s_v(u), t_v(u)
  }
  return Eigen::Vector2d(data.origin + sD * data.axis + bD * data.across);
}

ViewPartMaps buildViewPartMaps(const ViewFeatures& model, const ViewFeatures& data,
                               const PartMapOptions& o) {
  ViewPartMaps v;
  v.role = data.role;
  const bool usable =
      [](const ViewFeatures& f) {
        return (f.status == FeatureStatus::kOk || f.status == FeatureStatus::kPartial) &&
               !f.labels.empty();
      }(model) &&
      (data.status == FeatureStatus::kOk || data.status == FeatureStatus::kPartial) &&
      !data.labels.empty();
  if (!usable) return v;
  const bool side = isSideRole(data.role);
  for (int i = 1; i < kBodyPartCount; ++i) {
    const BodyPart part = static_cast<BodyPart>(i);
    if (side) {
      // A side view labels its near limbs only (the far ones are hidden behind the body).
      const bool leftView = data.role == ViewRole::kLeft;
      if ((part == BodyPart::kLeftArm || part == BodyPart::kLeftLeg) && !leftView) continue;
      if ((part == BodyPart::kRightArm || part == BodyPart::kRightLeg) && leftView) continue;
    }
    PartMap& m = v.parts[static_cast<size_t>(i)];
    m.part = part;
    m.maxOutsidePx = o.maxOutsidePx;
    m.minWidthPx = o.minWidthPx;
    const bool acrossAxis = isArm(part) && !side;
    m.model = slicePart(model.labels, part, model.limits, acrossAxis, o);
    m.data = slicePart(data.labels, part, data.limits, acrossAxis, o);
    if (side && isArm(part) && m.valid()) {
      // The near arm of a side view is laid along the body from the front view's arm; where
      // the detector could not follow it (a coat, a sleeve on the torso) its label covers a
      // fraction of the arm's rows, and the map would move the whole arm by its error.
      const double scale = (data.limits.soleY - data.limits.headTopY) /
                           std::max(model.limits.soleY - model.limits.headTopY, 1.0);
      const double want = static_cast<double>(m.model.valid.size()) * scale;
      if (static_cast<double>(m.data.valid.size()) < o.minSideArmCoverage * want) {
        m.data.present = false;
      }
    }
  }
  return v;
}

}  // namespace modelcap
