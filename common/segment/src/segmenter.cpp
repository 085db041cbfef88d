#include "modelcap/segment/segmenter.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "modelcap/core/strings.hpp"
#include "modelcap/segment/chain.hpp"

namespace modelcap {
namespace {

constexpr int kLutBits = 5;  // per channel: 32 KiB tables stay in the L1 cache
constexpr int kLutSize = 1 << (3 * kLutBits);
constexpr uint8_t kClassWeak = 128;
constexpr uint8_t kClassStrong = 255;

inline int lutIndex(const uint8_t* p) {
  return ((p[0] >> 3) << 10) | ((p[1] >> 3) << 5) | (p[2] >> 3);
}

std::array<double, 3> chromaticity(cv::Vec3b c, double e) {
  const double s = c[0] + c[1] + c[2] + 3 * e;
  return {(c[0] + e) / s, (c[1] + e) / s, (c[2] + e) / s};
}

double greyDistance(const std::array<double, 3>& k) {
  double g2 = 0;
  for (double v : k) g2 += (v - 1.0 / 3.0) * (v - 1.0 / 3.0);
  return std::sqrt(g2);
}

// Puts `why` first in the result's reason ("ok" means there was none).
void prependReason(Segmentation* out, const std::string& why) {
  out->reason = out->reason == "ok" ? why : why + "; " + out->reason;
}

// A result with no person yet: what a segmentation fills in is cleared (the mask, the reason
// and the key colour are left to the caller).
void clearResult(Segmentation* out) {
  out->status = SegmentStatus::kBadInput;
  out->flags = kFlagEmpty;
  out->chain.clear();
  out->chainCode.clear();
  out->bbox = cv::Rect();
  out->area = 0;
  out->blobs = 0;
  out->alpha.release();
  out->despilled.release();
}

bool touchesBorder(const cv::Rect& r, cv::Size s, std::string* sides) {
  std::vector<std::string> v;
  if (r.x <= 0) v.push_back("left");
  if (r.y <= 0) v.push_back("top");
  if (r.x + r.width >= s.width) v.push_back("right");
  if (r.y + r.height >= s.height) v.push_back("bottom");
  *sides = join(v, ", ");
  return !v.empty();
}

}  // namespace

namespace {

// Fills bands of the key's colour across the person (CV_8U 0/255 mask, in place). Candidates
// are what a vertical closing over maxGap rows adds (background with the person just above
// and below), taken one connected piece at a time; a piece is filled when it is a band: as
// wide as it is high at least, about as high all along (between its 20th and 80th
// percentiles), and open onto the backdrop at both ends. The wedge under an arm or between the
// feet grows steadily and closes at one end: it stays open. Returns the pixels filled.
int fillBands(cv::Mat& mask, int maxGap, cv::Mat* added, cv::Mat* labels) {
  // What a vertical closing adds, by rows with the last person row of each column.
  added->create(mask.size(), CV_8U);
  added->setTo(0);
  std::vector<int> last(static_cast<size_t>(mask.cols), -1);
  cv::Rect span;  // of the added pixels
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (!m[x]) continue;
      int& l = last[static_cast<size_t>(x)];
      const int gap = y - l - 1;
      if (l >= 0 && gap > 0 && gap <= maxGap) {
        for (int r = l + 1; r < y; ++r) added->at<uint8_t>(r, x) = 255;
        span |= cv::Rect(x, l + 1, 1, gap);
      }
      l = y;
    }
  }
  if (span.empty()) return 0;
  // Pieces of it, in the box of what was added only.
  cv::Mat stats, centroids;
  const cv::Mat sub = (*added)(span);
  const int n = cv::connectedComponentsWithStats(sub, *labels, stats, centroids, 8, CV_32S);
  const cv::Point o = span.tl();
  int filled = 0;
  std::vector<int> height;
  for (int k = 1; k < n; ++k) {
    // In the labels' (span) coordinates; the mask's are these plus o.
    const cv::Rect r(stats.at<int>(k, cv::CC_STAT_LEFT), stats.at<int>(k, cv::CC_STAT_TOP),
                     stats.at<int>(k, cv::CC_STAT_WIDTH), stats.at<int>(k, cv::CC_STAT_HEIGHT));
    if (r.width < 4) continue;
    // Its height in each column.
    height.assign(static_cast<size_t>(r.width), 0);
    for (int y = r.y; y < r.br().y; ++y) {
      const int* l = labels->ptr<int>(y);
      for (int x = r.x; x < r.br().x; ++x) height[static_cast<size_t>(x - r.x)] += l[x] == k;
    }
    std::vector<int> sorted = height;
    std::sort(sorted.begin(), sorted.end());
    const int lo = sorted[sorted.size() / 5], hi = sorted[(sorted.size() * 4) / 5];
    if (hi == 0 || hi - lo > std::max(3, (2 * hi) / 5) || r.width < hi) continue;
    // Open at both ends: beside its end columns, the backdrop for at least half its rows.
    auto open = [&](int end, int beside) {
      if (beside + o.x < 0 || beside + o.x >= mask.cols) return true;
      int rows = 0, background = 0;
      for (int y = r.y; y < r.br().y; ++y) {
        if (labels->at<int>(y, end) != k) continue;
        ++rows;
        background += mask.at<uint8_t>(y + o.y, beside + o.x) ? 0 : 1;
      }
      return 2 * background >= rows;
    };
    if (!open(r.x, r.x - 1) || !open(r.br().x - 1, r.br().x)) continue;
    for (int y = r.y; y < r.br().y; ++y) {
      const int* l = labels->ptr<int>(y);
      uint8_t* m = mask.ptr<uint8_t>(y + o.y) + o.x;
      for (int x = r.x; x < r.br().x; ++x) {
        if (l[x] == k) m[x] = 255, ++filled;
      }
    }
  }
  return filled;
}

}  // namespace

const char* toString(SegmentStatus status) {
  switch (status) {
    case SegmentStatus::kOk:
      return "ok";
    case SegmentStatus::kNoPerson:
      return "no person";
    case SegmentStatus::kBadInput:
      return "bad input";
    case SegmentStatus::kBadKey:
      return "bad key";
  }
  return "?";
}

Status SegmenterOptions::validate() const {
  auto in01 = [](double v) { return std::isfinite(v) && v >= 0.0 && v <= 1.0; };
  if (keyBorderPx < 0) return invalidArgument("segmenter: keyBorderPx must be >= 0");
  if (!(std::isfinite(noisyAboveNoise) && noisyAboveNoise >= 0)) {
    return invalidArgument("segmenter: noisyAboveNoise must be >= 0 (0 = never)");
  }
  if (noisyKeyMeanPx < 0 || noisyKeyMeanPx > 31 || (noisyKeyMeanPx > 1 && noisyKeyMeanPx % 2 == 0)) {
    return invalidArgument("segmenter: noisyKeyMeanPx must be 0, 1 or an odd size up to 31");
  }
  if (!(keyRetuneTolerance >= 0 && keyRetuneTolerance < 1)) {
    return invalidArgument("segmenter: keyRetuneTolerance must be in [0, 1)");
  }
  if (!(minKeySaturation > 0 && minKeySaturation < 0.8)) {
    return invalidArgument("segmenter: minKeySaturation must be in (0, 0.8)");
  }
  if (!(darkBias >= 0 && darkBias <= 64)) return invalidArgument("segmenter: darkBias in [0, 64]");
  if (!(darkRetryBias == 0 || (darkRetryBias > darkBias && darkRetryBias <= 255))) {
    return invalidArgument(str("segmenter: darkRetryBias (", darkRetryBias,
                               ") must be 0 (no dark try) or in (darkBias, 255] (darkBias ",
                               darkBias, ")"));
  }
  if (!in01(keyLikeThreshold) || !in01(weakThreshold) || !in01(strongThreshold) ||
      !(keyLikeThreshold < weakThreshold && weakThreshold <= strongThreshold)) {
    return invalidArgument(
        str("segmenter: need 0 <= keyLikeThreshold < weakThreshold <= strongThreshold <= 1 (got ",
            keyLikeThreshold, ", ", weakThreshold, ", ", strongThreshold, ")"));
  }
  if (!(weakNoiseFactor >= 0) || !(minWeakThreshold > keyLikeThreshold)) {
    return invalidArgument(str("segmenter: need weakNoiseFactor >= 0 and minWeakThreshold > "
                               "keyLikeThreshold (got ", weakNoiseFactor, ", ", minWeakThreshold,
                               ", ", keyLikeThreshold, ")"));
  }
  if (!(plateChromaGain > 0) || !(plateLumaGain > 0) || !in01(plateShadowTolerance) ||
      !(plateHighlightTolerance >= 0)) {
    return invalidArgument("segmenter: plate gains must be > 0, tolerances >= 0 (shadow <= 1)");
  }
  if (!(floorFraction >= 0 && floorFraction <= 0.3)) {
    return invalidArgument(str("segmenter: floorFraction (", floorFraction, ") must be in [0, 0.3]"));
  }
  if (!(notchRadiusFraction >= 0 && notchRadiusFraction <= 0.05) ||
      !(notchDarkness > 0 && notchDarkness <= 1)) {
    return invalidArgument(str("segmenter: need notchRadiusFraction in [0, 0.05] (0: off) and "
                               "notchDarkness in (0, 1] (got ", notchRadiusFraction, ", ",
                               notchDarkness, ")"));
  }
  if (morphRadiusPx < 0 || morphRadiusPx > 15) {
    return invalidArgument("segmenter: morphRadiusPx must be in [0, 15]");
  }
  if (minBlobAreaPx < 1 || minPersonAreaPx < minBlobAreaPx) {
    return invalidArgument("segmenter: need 1 <= minBlobAreaPx <= minPersonAreaPx");
  }
  if (!in01(secondBlobFraction)) return invalidArgument("segmenter: secondBlobFraction in [0, 1]");
  if (!(joinGapFraction >= 0 && joinGapFraction <= 0.3)) {
    return invalidArgument("segmenter: joinGapFraction in [0, 0.3] (0: never join pieces)");
  }
  if (maxFilledHoleAreaPx < 0) return invalidArgument("segmenter: maxFilledHoleAreaPx >= 0");
  if (!in01(holeKeyFraction)) return invalidArgument("segmenter: holeKeyFraction in [0, 1]");
  if (!in01(minAreaFraction) || !in01(maxAreaFraction) || minAreaFraction >= maxAreaFraction) {
    return invalidArgument("segmenter: need 0 <= minAreaFraction < maxAreaFraction <= 1");
  }
  if (refinePasses < 0 || refinePasses > 8) return invalidArgument("segmenter: refinePasses 0..8");
  if (!(edgeAlphaThreshold > 0 && edgeAlphaThreshold < 1) || !(edgeMinContrast >= 0)) {
    return invalidArgument("segmenter: edgeAlphaThreshold in (0, 1), edgeMinContrast >= 0");
  }
  if (despillRadiusPx < 1 || despillRadiusPx > 64) {
    return invalidArgument("segmenter: despillRadiusPx in [1, 64]");
  }
  if (keyMode == KeyMode::kGiven) {
    const double sat = greyDistance(chromaticity(keyColour, darkBias));
    if (sat < minKeySaturation) {
      return invalidArgument(str("segmenter: the given key colour is too grey (saturation ", sat,
                                 " < minKeySaturation ", minKeySaturation, ")"));
    }
  }
  return Status::ok();
}

struct Segmenter::Impl {
  SegmenterOptions o;
  // Chroma-key tables, indexed by lutIndex: class (0 / weak / strong), soft alpha, and the
  // chroma distance the class comes from.
  std::vector<uint8_t> lutClass, lutAlpha;
  std::vector<float> lutDistance;
  std::vector<uint8_t> spareClass, spareAlpha;  // the dark try's (swapTables)
  std::vector<float> spareDistance;
  double weak = 0;  // the weak threshold lutClass holds: weakThreshold but during a second try
  int darkFloorRow = -1;  // the dark try: rows from here down keep the standard classes
  int piecesBottom = 0;   // segmentPerson: the lowest row of the person's pieces, far ones too
  std::vector<cv::Vec3b> strip;  // the border strip the key came from
  bool hasLut = false;
  cv::Vec3b lutKey{0, 0, 0};
  std::array<double, 3> lutKeyChroma{0, 0, 0};
  cv::Mat plate;  // clean plate, BGR
  bool plateKeyValid = false;
  cv::Vec3b plateKey{0, 0, 0};
  // Scratch.
  cv::Mat smoothed;
  cv::Mat cls, roiMask, tmp, tmp2, inner, outer, bandHi, bandLo, refined, changed, focus;
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  std::vector<cv::Point> notchPixels;

  uint8_t classOf(double d) const {
    return d >= o.strongThreshold ? kClassStrong : (d >= weak ? kClassWeak : 0);
  }
  uint8_t alphaOf(double d) const {
    const double a = (d - o.keyLikeThreshold) / (o.strongThreshold - o.keyLikeThreshold);
    return cv::saturate_cast<uint8_t>(255.0 * std::clamp(a, 0.0, 1.0));
  }

  // The tables for `key`, their key and its chromaticity.
  void buildLut(cv::Vec3b key) {
    fillTables(key, o.darkBias);
    lutKey = key;
    lutKeyChroma = chromaticity(key, o.darkBias);
    hasLut = true;
  }
  // Fills lutClass, lutAlpha and lutDistance for `key` with `e` grey levels added before
  // chromaticity (o.darkBias, or darkRetryBias during the dark try), at the weak threshold
  // `weak`.
  void fillTables(cv::Vec3b key, double e) {
    lutClass.resize(kLutSize);
    lutAlpha.resize(kLutSize);
    lutDistance.resize(kLutSize);
    const auto k = chromaticity(key, e);
    const double g = std::max(1e-9, greyDistance(k));
    const double step = 256.0 / (1 << kLutBits);
    for (int b = 0; b < (1 << kLutBits); ++b) {
      const double vb = b * step + (step - 1) / 2 + e;
      for (int gi = 0; gi < (1 << kLutBits); ++gi) {
        const double vg = gi * step + (step - 1) / 2 + e;
        for (int r = 0; r < (1 << kLutBits); ++r) {
          const double vr = r * step + (step - 1) / 2 + e;
          const double s = vb + vg + vr;
          const double db = vb / s - k[0], dg = vg / s - k[1], dr = vr / s - k[2];
          const double d = std::sqrt(db * db + dg * dg + dr * dr) / g;
          const int i = (b << (2 * kLutBits)) | (gi << kLutBits) | r;
          lutDistance[i] = static_cast<float>(d);
          lutClass[i] = classOf(d);
          lutAlpha[i] = alphaOf(d);
        }
      }
    }
  }
  // Exchanges the tables with the spare ones: the dark try fills the spare ones in place of
  // the standard tables and gives them back unchanged.
  void swapTables() {
    std::swap(lutClass, spareClass);
    std::swap(lutAlpha, spareAlpha);
    std::swap(lutDistance, spareDistance);
  }

  void ensureLut(cv::Vec3b key) {
    const auto k = chromaticity(key, o.darkBias);
    double d2 = 0;
    for (int c = 0; c < 3; ++c) d2 += (k[c] - lutKeyChroma[c]) * (k[c] - lutKeyChroma[c]);
    if (!hasLut || std::sqrt(d2) > o.keyRetuneTolerance) buildLut(key);
  }

  // The tightest weak threshold the screen allows: weakNoiseFactor x the 99th percentile of
  // the border strip's chroma distance under the current key (as the table has it, so the
  // two agree), within [minWeakThreshold, weakThreshold].
  double tightWeak() {
    const double noise = stripNoise();
    if (o.weakNoiseFactor <= 0 || noise < 0) return o.weakThreshold;
    return std::clamp(o.weakNoiseFactor * noise, std::min(o.minWeakThreshold, o.weakThreshold),
                      o.weakThreshold);
  }
  // The 99th percentile of the border strip's chroma distance under the current key (as the
  // table has it), leaving out what is certainly the subject (a foot on the bottom border);
  // -1 without a strip (given key, plate).
  double stripNoise() {
    if (strip.size() < 100 || plateMode()) return -1;
    std::vector<float>& d = noiseScratch;
    d.clear();
    for (const cv::Vec3b& p : strip) {
      const float v = lutDistance[lutIndex(&p[0])];
      if (v < o.strongThreshold) d.push_back(v);
    }
    if (d.size() < 100) return -1;
    auto q = d.begin() + static_cast<std::ptrdiff_t>(0.99 * static_cast<double>(d.size() - 1));
    std::nth_element(d.begin(), q, d.end());
    return *q;
  }
  // Rebuilds the class table for weak threshold w.
  void setWeak(double w) {
    if (w == weak) return;
    weak = w;
    for (int i = 0; i < kLutSize; ++i) lutClass[i] = classOf(lutDistance[i]);
  }
  // Steps 2-7 of segment(): the person from the classes of the current tables.
  // `classes`: the image the classes come from (bgr, or its 3x3 mean on a noisy screen).
  void segmentPerson(const cv::Mat& bgr, const cv::Mat& classes, Segmentation* out);
  Segmentation retry;  // scratch of the second tries (tighter, dark)
  std::vector<cv::Rect> sideBlobs;  // of the last try: large blobs beside the person
  std::vector<float> noiseScratch;

  // Clean-plate difference score of pixel c against plate pixel p (0 = background).
  double plateScore(const uint8_t* c, const uint8_t* p) const {
    const double e = o.darkBias;
    const double sc = c[0] + c[1] + c[2] + 3 * e, sp = p[0] + p[1] + p[2] + 3 * e;
    double d2 = 0;
    for (int i = 0; i < 3; ++i) {
      const double dc = (c[i] + e) / sc - (p[i] + e) / sp;
      d2 += dc * dc;
    }
    const double ratio = sc / sp;
    const double dl = std::max(
        {0.0, (1.0 - o.plateShadowTolerance) - ratio, ratio - (1.0 + o.plateHighlightTolerance)});
    return std::max(std::sqrt(d2) * o.plateChromaGain, dl * o.plateLumaGain);
  }

  bool plateMode() const { return o.method == SegmentMethod::kPlateDifference; }

  // Alpha of pixel (x, y) of `bgr` (full-image coordinates).
  uint8_t alphaAt(const cv::Mat& bgr, int x, int y) const {
    const uint8_t* c = bgr.ptr<uint8_t>(y) + 3 * x;
    if (plateMode()) return alphaOf(plateScore(c, plate.ptr<uint8_t>(y) + 3 * x));
    return lutAlpha[lutIndex(c)];
  }

  // Re-decides the pixels within 1 px of the mask's rim by a local two-colour model: the
  // subject colour S (mean of mask pixels >= 2 px inside, sampled every other pixel of a 7x7
  // window), the backdrop K (mean of pixels >= 2 px outside; the plate pixel in plate mode) and the
  // pixel's mixing fraction a = (P - K).(S - K) / |S - K|^2, which is linear in coverage (unlike
  // chroma).
  // With `focus` (CV_8U, roi size), only pixels where it is non-zero are re-decided. Returns
  // the pixels that changed (non-zero) in `changed`.
  void refineEdges(const cv::Mat& bgr, const cv::Rect& roi, const cv::Mat* focus,
                   cv::Mat* changed) {
    const cv::Mat cross = cv::getStructuringElement(cv::MORPH_CROSS, {3, 3});
    const cv::Mat box5 = cv::getStructuringElement(cv::MORPH_RECT, {5, 5});
    cv::erode(roiMask, inner, box5, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::dilate(roiMask, outer, box5, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::dilate(roiMask, bandHi, cross);
    cv::erode(roiMask, bandLo, cross, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    refined = roiMask.clone();
    const int w = roi.width, h = roi.height;
    const int thr = static_cast<int>(std::lround(o.edgeAlphaThreshold * 1024));
    for (int y = 0; y < h; ++y) {
      const uint8_t* hi = bandHi.ptr<uint8_t>(y);
      const uint8_t* lo = bandLo.ptr<uint8_t>(y);
      uint8_t* dst = refined.ptr<uint8_t>(y);
      const uint8_t* f = focus ? focus->ptr<uint8_t>(y) : nullptr;
      for (int x = 0; x < w; ++x) {
        if (hi[x] == lo[x]) continue;  // not within 1 px of the rim
        if (f && !f[x]) continue;
        // A subject pixel of certain chroma stays (its coverage is above the threshold).
        if (lo[x] == 0 && dst[x] && cls.at<uint8_t>(roi.y + y, roi.x + x) == kClassStrong &&
            !plateMode()) {
          continue;
        }
        int sS[3] = {0, 0, 0}, sK[3] = {0, 0, 0}, nS = 0, nK = 0;
        // A 7x7 window, or 11x11 where the rim is slanted or ragged and the smaller one holds
        // no subject (or no backdrop) sample.
        for (int r = 3; r <= 5 && (nS == 0 || (nK == 0 && !plateMode())); r += 2) {
          sS[0] = sS[1] = sS[2] = sK[0] = sK[1] = sK[2] = nS = nK = 0;
          const int y0 = y - r >= 0 ? y - r : y - 1, y1 = std::min(h - 1, y + r);
          const int x0 = x - r >= 0 ? x - r : x - 1, x1 = std::min(w - 1, x + r);
          for (int yy = std::max(0, y0); yy <= y1; yy += 2) {
            const uint8_t* in = inner.ptr<uint8_t>(yy);
            const uint8_t* ou = outer.ptr<uint8_t>(yy);
            const uint8_t* c = bgr.ptr<uint8_t>(roi.y + yy) + 3 * roi.x;
            for (int xx = std::max(0, x0); xx <= x1; xx += 2) {
              if (in[xx]) {
                sS[0] += c[3 * xx];
                sS[1] += c[3 * xx + 1];
                sS[2] += c[3 * xx + 2];
                ++nS;
              } else if (!ou[xx] && !plateMode()) {
                sK[0] += c[3 * xx];
                sK[1] += c[3 * xx + 1];
                sK[2] += c[3 * xx + 2];
                ++nK;
              }
            }
          }
        }
        if (nS == 0) continue;
        double K[3];
        if (plateMode()) {
          const uint8_t* q = plate.ptr<uint8_t>(roi.y + y) + 3 * (roi.x + x);
          for (int c = 0; c < 3; ++c) K[c] = q[c];
        } else {
          if (nK == 0) continue;
          for (int c = 0; c < 3; ++c) K[c] = double(sK[c]) / nK;
        }
        const uint8_t* P = bgr.ptr<uint8_t>(roi.y + y) + 3 * (roi.x + x);
        double num = 0, den = 0;
        for (int c = 0; c < 3; ++c) {
          const double d = double(sS[c]) / nS - K[c];
          num += (P[c] - K[c]) * d;
          den += d * d;
        }
        if (den < o.edgeMinContrast * o.edgeMinContrast) continue;
        dst[x] = num * 1024 >= thr * den ? 255 : 0;
      }
    }
    if (changed) cv::compare(refined, roiMask, *changed, cv::CMP_NE);
    std::swap(roiMask, refined);
  }

  void classify(const cv::Mat& bgr) {
    cls.create(bgr.size(), CV_8U);
    const int w = bgr.cols;
    if (plateMode()) {
      for (int y = 0; y < bgr.rows; ++y) {
        const uint8_t* p = bgr.ptr<uint8_t>(y);
        const uint8_t* q = plate.ptr<uint8_t>(y);
        uint8_t* out = cls.ptr<uint8_t>(y);
        for (int x = 0; x < w; ++x) out[x] = classOf(plateScore(p + 3 * x, q + 3 * x));
      }
      return;
    }
    classifyRows(bgr, 0, lutClass.data());
    // During the dark try, the rows from darkFloorRow down are classified with the standard
    // table (set aside in spareClass): see segment().
    if (darkFloorRow >= 0 && darkFloorRow < bgr.rows) classifyRows(bgr, darkFloorRow, spareClass.data());
  }
  // The first row of the floor zone under a person whose box is `box`: its bottom
  // o.floorFraction of the box's height (at least 8 rows), feet and contact shadows.
  // floorFraction 0: no floor zone (INT_MAX).
  int floorRow(const cv::Rect& box) const {
    if (o.floorFraction <= 0) return std::numeric_limits<int>::max();
    return box.br().y - std::max(8, static_cast<int>(std::lround(o.floorFraction * box.height)));
  }

  // Notches that clothes of the key's hue, darker than the screen, leave in the rim (a navy
  // stripe on a blue screen bites into the outline where it meets the backdrop): what a
  // closing of the mask (in roi, 0/255) adds is taken into it where the pixel is darker than
  // notchDarkness x the backdrop around it (the mean, in a sparse window, of the pixels the
  // closing left outside). Chroma cannot tell such pixels from the screen, brightness can; the
  // closing keeps it to concavities no wider than the element. Not in the floor zone, where
  // contact shadows are dark pixels of the key's hue too. `person`: the person's box. Returns
  // the pixels added.
  int fillDarkNotches(const cv::Mat& classes, const cv::Rect& roi, const cv::Rect& person) {
    const int r = static_cast<int>(std::lround(o.notchRadiusFraction * person.height));
    if (r < 1 || plateMode()) return 0;  // a plate has no key hue: its dark pixels are shadows
    // Nothing beyond the roi: with the default border the erosion would keep what the
    // dilation spread towards the roi's edge, and fill between the person and the edge.
    cv::morphologyEx(roiMask, tmp, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_RECT, {2 * r + 1, 2 * r + 1}), {-1, -1},
                     1, cv::BORDER_CONSTANT, cv::Scalar(0));
    const int window = 2 * r + 2;
    const int rows = std::min(roi.height, floorRow(person) - roi.y);  // roi.y >= 0: no overflow
    notchPixels.clear();
    auto brightness = [&](int x, int y) {
      const uint8_t* p = classes.ptr<uint8_t>(y + roi.y) + 3 * (x + roi.x);
      return p[0] + p[1] + p[2];
    };
    for (int y = 0; y < rows; ++y) {
      const uint8_t* closed = tmp.ptr<uint8_t>(y);
      const uint8_t* mask = roiMask.ptr<uint8_t>(y);
      for (int x = 0; x < roi.width; ++x) {
        if (!closed[x] || mask[x]) continue;
        int sum = 0, n = 0;
        for (int yy = std::max(0, y - window); yy <= std::min(roi.height - 1, y + window); yy += 4) {
          const uint8_t* c = tmp.ptr<uint8_t>(yy);
          for (int xx = std::max(0, x - window); xx <= std::min(roi.width - 1, x + window); xx += 4) {
            if (c[xx]) continue;
            sum += brightness(xx, yy);
            ++n;
          }
        }
        if (n > 0 && brightness(x, y) < o.notchDarkness * sum / n) notchPixels.emplace_back(x, y);
      }
    }
    for (const cv::Point& p : notchPixels) roiMask.at<uint8_t>(p) = 255;
    return static_cast<int>(notchPixels.size());
  }

  // Classes of rows [fromRow, end) of `image` into cls with the class table `lut`.
  void classifyRows(const cv::Mat& image, int fromRow, const uint8_t* lut) {
    const cv::Mat bgr = image.rowRange(fromRow, image.rows);
    cv::Mat dst = cls.rowRange(fromRow, cls.rows);
    const int w = bgr.cols;
    int rows = bgr.rows, cols = w;
    if (bgr.isContinuous() && dst.isContinuous()) {
      cols *= rows;
      rows = 1;
    }
    for (int y = 0; y < rows; ++y) {
      const uint8_t* p = bgr.ptr<uint8_t>(y);
      uint8_t* out = dst.ptr<uint8_t>(y);
      int x = 0;
#if CV_SIMD128
      // Table indices of 16 pixels at a time with 128-bit SIMD, then 16 table reads.
      alignas(16) uint16_t idx[16];
      for (; x + 16 <= cols; x += 16, p += 48) {
        cv::v_uint8x16 vb, vg, vr;
        cv::v_load_deinterleave(p, vb, vg, vr);
        cv::v_uint16x8 b0, b1, g0, g1, r0, r1;
        cv::v_expand(vb, b0, b1);
        cv::v_expand(vg, g0, g1);
        cv::v_expand(vr, r0, r1);
        cv::v_store_aligned(idx, cv::v_shl<10>(cv::v_shr<3>(b0)) | cv::v_shl<5>(cv::v_shr<3>(g0)) |
                                     cv::v_shr<3>(r0));
        cv::v_store_aligned(idx + 8, cv::v_shl<10>(cv::v_shr<3>(b1)) |
                                         cv::v_shl<5>(cv::v_shr<3>(g1)) | cv::v_shr<3>(r1));
        for (int i = 0; i < 16; ++i) out[x + i] = lut[idx[i]];
      }
#endif
      for (; x < cols; ++x, p += 3) out[x] = lut[lutIndex(p)];
    }
  }
};

Segmenter::Segmenter(const SegmenterOptions& options) : impl_(std::make_unique<Impl>()) {
  const Status s = options.validate();
  MC_CHECK(s.isOk(), s.message().c_str());
  impl_->o = options;
  impl_->weak = options.weakThreshold;
  if (options.method == SegmentMethod::kChromaKey) {
    impl_->buildLut(options.keyColour);
  }
}
Segmenter::~Segmenter() = default;
Segmenter::Segmenter(Segmenter&&) noexcept = default;
Segmenter& Segmenter::operator=(Segmenter&&) noexcept = default;

const SegmenterOptions& Segmenter::options() const {
  return impl_->o;
}
cv::Vec3b Segmenter::currentKey() const {
  return impl_->lutKey;
}

double Segmenter::chromaScore(cv::Vec3b bgr) const {
  return chromaDistance(bgr, impl_->lutKey, impl_->o.darkBias);
}

Status Segmenter::setCleanPlate(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return invalidArgument("segmenter: the clean plate must be a non-empty BGR8 image");
  }
  impl_->plate = bgr.clone();
  impl_->plateKeyValid = false;
  if (impl_->o.keyMode == KeyMode::kPlate && impl_->o.method == SegmentMethod::kChromaKey) {
    auto key = estimateKeyColour(bgr, 0, impl_->o.minKeySaturation);
    if (!key) return key.status();
    impl_->plateKey = *key;
    impl_->plateKeyValid = true;
    impl_->buildLut(*key);
  }
  return Status::ok();
}

void Segmenter::segment(const cv::Mat& bgr, Segmentation* out) {
  Impl& m = *impl_;
  const SegmenterOptions& o = m.o;
  clearResult(out);
  out->keyColour = cv::Vec3b(0, 0, 0);
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    out->mask.release();
    out->reason = bgr.empty() ? "bad input: empty image"
                              : str("bad input: need an 8-bit BGR image (OpenCV type ", bgr.type(),
                                    ", ", bgr.channels(), " channels)");
    return;
  }
  // The mask stays empty (all background) on the early returns below.
  out->mask.create(bgr.size(), CV_8U);
  auto emptyMask = [&] { out->mask.setTo(0); };

  if (static_cast<int64_t>(bgr.cols) * bgr.rows < o.minPersonAreaPx) {
    emptyMask();
    out->status = SegmentStatus::kNoPerson;
    out->reason = str("no person: the image (", bgr.cols, "x", bgr.rows,
                      ") is smaller than min person area ", o.minPersonAreaPx, " px");
    return;
  }

  // 1. Key colour / plate.
  bool keyOnMean = false;  // the key was found only on a mean of the image (a noisy one)
  if (m.plateMode()) {
    if (m.plate.empty() || m.plate.size() != bgr.size()) {
      emptyMask();
      out->status = SegmentStatus::kBadKey;
      out->reason = m.plate.empty() ? "bad key: plate difference mode without a clean plate"
                                    : str("bad key: clean plate is ", m.plate.cols, "x",
                                          m.plate.rows, ", image ", bgr.cols, "x", bgr.rows);
      return;
    }
  } else {
    cv::Vec3b key = o.keyColour;
    if (o.keyMode == KeyMode::kAuto) {
      auto est = estimateKeyColour(bgr, o.keyBorderPx, o.minKeySaturation, &m.strip);
      if (!est && o.noisyKeyMeanPx > 1) {
        // Per-pixel noise spreads the screen's chromaticities until no peak stands out: the
        // key is found on a mean of the image, and the image is treated as noisy.
        cv::blur(bgr, m.smoothed, {o.noisyKeyMeanPx, o.noisyKeyMeanPx});
        auto onMean = estimateKeyColour(m.smoothed, o.keyBorderPx, o.minKeySaturation, &m.strip);
        if (onMean) {
          est = onMean;
          borderStrip(bgr, o.keyBorderPx, &m.strip);  // the screen's own spread, for its noise
          keyOnMean = true;
        }
      }
      if (!est) {
        emptyMask();
        out->status = SegmentStatus::kBadKey;
        out->reason = str("bad key: ", est.status().message());
        return;
      }
      key = *est;
    } else if (o.keyMode == KeyMode::kPlate) {
      if (!m.plateKeyValid) {
        emptyMask();
        out->status = SegmentStatus::kBadKey;
        out->reason = "bad key: key mode 'plate' without a clean plate";
        return;
      }
      key = m.plateKey;
    }
    m.ensureLut(key);
    out->keyColour = m.lutKey;
  }

  // A noisy screen (and noisy dark clothes on it) is classified on a 3x3 mean of the image,
  // which takes a third off the noise; the rim is decided on the image itself. Navy sleeves
  // on the harsh preset's screen kept the bare arms off the person without it.
  // A very noisy one (noisyAboveNoise, or a key found only on a mean) too, and the result
  // says so (kFlagNoisy).
  const double noise = o.keyMode == KeyMode::kAuto ? m.stripNoise() : -1;
  const bool noisy = keyOnMean || (o.noisyAboveNoise > 0 && noise > o.noisyAboveNoise);
  const bool smooth = noisy || (o.smoothAboveNoise > 0 && noise > o.smoothAboveNoise);
  struct SayNoisy {
    Segmentation* out;
    bool noisy;
    double noise;
    ~SayNoisy() {
      if (!noisy || out->status != SegmentStatus::kOk) return;
      out->flags |= kFlagNoisy;
      const std::string why =
          str("the image is noisy (the screen's chroma spread ", std::lround(noise * 100) / 100.0,
              "): keyed on a smoothed copy, so the outline is less exact; more light or a "
              "lower camera gain helps");
      prependReason(out, why);
    }
  } sayNoisy{out, noisy, noise};
  if (smooth) {
    cv::blur(bgr, m.smoothed, {3, 3});  // 5x5 measured worse at 20 and 30 grey levels
    // The strip as classified, for the tighter try's tolerance below.
    borderStrip(m.smoothed, o.keyBorderPx, &m.strip);
  }
  const cv::Mat& classes = smooth ? m.smoothed : bgr;
  m.segmentPerson(bgr, classes, out);
  const int piecesBottom = m.piecesBottom;  // the first try's lowest piece, for the floor zone
  // A person in pieces at the standard tolerance, on a screen clean enough for a tighter one:
  // clothes close to the key's colour (light blue stripes on a blue screen) that the spread of
  // this screen tells from it. The tighter try is kept when the person comes out in fewer
  // pieces; elsewhere it is never used, as shadows on the floor pass a tight tolerance too.
  // Bands that were filled get it too (the side views of a striped shirt come out cleaner),
  // and the dark try after it: a belt of the key's own colour costs two more passes and two
  // rebuilds of the tables, none kept. A second person standing beside the first does not
  // (kFlagSeveralBlobs from blobs beside it only).
  const bool stackedOthers = (out->flags & kFlagSeveralBlobs) && m.sideBlobs.empty();
  if (o.keyMode != KeyMode::kAuto || m.plateMode() ||
      !((out->flags & (kFlagCameApart | kFlagJoinedPieces)) || stackedOthers)) {
    return;
  }
  auto inPieces = [](const Segmentation& s) {
    return (s.flags & kFlagCameApart ? 4 : 0) + (s.flags & kFlagSeveralBlobs ? 2 : 0) +
           (s.flags & kFlagJoinedPieces ? 1 : 0);
  };
  // A second try (in m.retry) is kept only when it is the same scene in fewer pieces: no
  // doubt the first try did not have, and nothing that stood beside the person (joined
  // through a floor shadow, which a second try lets through) taken into it.
  const std::vector<cv::Rect> beside = m.sideBlobs;
  auto keepRetry = [&](const std::string& why) {
    constexpr uint32_t kPieceFlags = kFlagCameApart | kFlagSeveralBlobs | kFlagJoinedPieces;
    bool tookInNeighbour = false;
    for (const cv::Rect& r : beside) {
      const cv::Point c(r.x + r.width / 2, r.y + r.height / 2);
      tookInNeighbour = tookInNeighbour || m.retry.bbox.contains(c);
    }
    const bool newDoubts = (m.retry.flags & ~out->flags & ~(kPieceFlags | kFlagKeyLikeClothes)) != 0;
    if (m.retry.status != SegmentStatus::kOk || inPieces(m.retry) >= inPieces(*out) ||
        newDoubts || tookInNeighbour) {
      return;
    }
    std::swap(*out, m.retry);
    out->flags |= kFlagKeyLikeClothes;
    prependReason(out, why);
  };
  const double standard = o.weakThreshold, tight = m.tightWeak();
  if (tight < standard - 0.01) {
    {
      struct Restore {
        Impl& m;
        double w;
        ~Restore() { m.setWeak(w); }
      } restore{m, standard};
      m.setWeak(tight);
      m.retry.keyColour = out->keyColour;
      m.segmentPerson(bgr, classes, &m.retry);
    }
    keepRetry(str("clothes close to the key's colour: segmented with a tighter tolerance (weak "
                  "threshold ", std::lround(tight * 100) / 100.0, " instead of ", standard,
                  ", as this screen's spread allows); avoid clothes in the key's colour"));
  }
  // Still in pieces: clothes of the key's own hue, darker than the screen (navy on blue).
  // The standard tables are set aside while the dark try's are filled in their place.
  if (o.darkRetryBias > 0 && inPieces(*out) > 0) {
    {
      m.swapTables();
      struct Restore {
        Impl& m;
        ~Restore() {
          m.swapTables();
          m.darkFloorRow = -1;
        }
      } restore{m};
      m.fillTables(m.lutKey, o.darkRetryBias);
      // The floor zone under the lowest piece in the person's columns, not under the kept
      // piece alone (navy trousers may have cut the legs off the body).
      cv::Rect span = out->bbox;
      span.height = std::max(span.br().y, piecesBottom) - span.y;
      m.darkFloorRow = std::max(0, m.floorRow(span));
      m.retry.keyColour = out->keyColour;
      m.segmentPerson(bgr, classes, &m.retry);
    }
    keepRetry(str("clothes of the key's hue, darker than the screen (navy on a blue screen?): "
                  "told from it by their brightness (dark bias ", o.darkRetryBias,
                  " instead of ", o.darkBias, "), so the outline may be off there; avoid "
                  "clothes in the key's colour"));
  }
}

void Segmenter::Impl::segmentPerson(const cv::Mat& bgr, const cv::Mat& classes,
                                    Segmentation* out) {
  Impl& m = *this;
  const SegmenterOptions& o = m.o;
  clearResult(out);
  m.piecesBottom = 0;
  out->mask.create(bgr.size(), CV_8U);
  out->mask.setTo(0);

  // 2. Per-pixel class, 3. seeded blobs.
  m.classify(classes);
  m.contours.clear();
  cv::findContours(m.cls, m.contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  struct Blob {
    int index;
    double area;  // pixels, approximately
  };
  std::vector<Blob> blobs;
  double largestUnseeded = 0;
  for (int i = 0; i < static_cast<int>(m.contours.size()); ++i) {
    const auto& c = m.contours[i];
    const double area = cv::contourArea(c) + cv::arcLength(c, true) / 2 + 1;
    if (area < o.minBlobAreaPx) continue;
    const cv::Rect r = cv::boundingRect(c);
    m.tmp.create(r.size(), CV_8U);
    m.tmp.setTo(0);
    cv::drawContours(m.tmp, m.contours, i, cv::Scalar(255), cv::FILLED, cv::LINE_8, cv::noArray(),
                     0, -r.tl());
    bool seeded = false;
    for (int y = 0; y < r.height && !seeded; ++y) {
      const uint8_t* t = m.tmp.ptr<uint8_t>(y);
      const uint8_t* k = m.cls.ptr<uint8_t>(y + r.y) + r.x;
      for (int x = 0; x < r.width; ++x) {
        if (t[x] && k[x] == kClassStrong) {
          seeded = true;
          break;
        }
      }
    }
    if (seeded) {
      blobs.push_back({i, area});
    } else {
      largestUnseeded = std::max(largestUnseeded, area);
    }
  }
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) {
    return a.area > b.area || (a.area == b.area && a.index < b.index);
  });
  out->blobs = static_cast<int>(blobs.size());
  if (blobs.empty() || blobs[0].area < o.minPersonAreaPx) {
    out->status = SegmentStatus::kNoPerson;
    out->reason = str("no person: no seeded foreground blob of at least ", o.minPersonAreaPx,
                      " px (largest ", blobs.empty() ? 0 : static_cast<int>(blobs[0].area),
                      " px seeded, ", static_cast<int>(largestUnseeded), " px unseeded)");
    return;
  }
  std::vector<std::string> reasons;
  const double personApprox = blobs[0].area;
  // Pieces of the person: blobs one above the other, a thin band apart (a belt or stripes in
  // the key's colour cut the person across), are joined to the largest, piece by piece.
  std::vector<char> joined(blobs.size(), 0);
  std::vector<cv::Rect> rects(blobs.size());
  // Points of the border of each large blob but the person's, to tell at the end whether it
  // became part of the person (m.contours is reused before then).
  std::vector<std::vector<cv::Point>> samples(blobs.size());
  for (size_t i = 0; i < blobs.size(); ++i) {
    const auto& c = m.contours[static_cast<size_t>(blobs[i].index)];
    rects[i] = cv::boundingRect(c);
    if (i == 0 || blobs[i].area < o.secondBlobFraction * personApprox) continue;
    for (size_t k = 0; k < 16; ++k) samples[i].push_back(c[k * c.size() / 16]);
  }
  // Large blobs standing beside the person (on the floor too, columns hardly in common: a
  // second person, a prop), which a tighter try must not take in through a floor shadow. A
  // piece of the person cut off by its clothes, like an arm beside the legs, ends well above
  // the floor.
  m.sideBlobs.clear();
  for (size_t i = 1; i < blobs.size(); ++i) {
    if (blobs[i].area < o.secondBlobFraction * personApprox) continue;
    const cv::Rect& r = rects[i];
    const cv::Rect& p0 = rects[0];
    const int cols = std::min(r.br().x, p0.br().x) - std::max(r.x, p0.x);
    const bool onTheFloor = std::abs(r.br().y - p0.br().y) <= 0.15 * p0.height;
    if (cols < 0.5 * std::min(r.width, p0.width) && onTheFloor) m.sideBlobs.push_back(r);
  }
  // Blob r lies above or below p (gap >= 0 rows between them) in p's columns: they share
  // half the narrower one's width at least.
  auto stacked = [](const cv::Rect& r, const cv::Rect& p, int* gap) {
    *gap = std::max(r.y - p.br().y, p.y - r.br().y);
    const int overlap = std::min(r.br().x, p.br().x) - std::max(r.x, p.x);
    return overlap >= 0.5 * std::min(r.width, p.width);
  };
  joined[0] = 1;
  cv::Rect pr = rects[0];
  int pieces = 1;
  const size_t joinable = std::min<size_t>(blobs.size(), 254);  // pieces are told apart in 8 bits
  for (bool grown = true; grown && o.joinGapFraction > 0;) {
    grown = false;
    for (size_t i = 1; i < joinable; ++i) {
      if (joined[i]) continue;
      const cv::Rect& r = rects[i];
      int gap = 0;
      if (!stacked(r, pr, &gap) || gap > o.joinGapFraction * (pr | r).height) continue;
      joined[i] = 1;
      pr |= r;
      ++pieces;
      grown = true;
    }
  }
  const int maxGap =
      o.joinGapFraction > 0 ? static_cast<int>(std::ceil(o.joinGapFraction * pr.height)) : 0;
  // Blobs next to the person's box are drawn with it: stripes of the key's colour may tie them
  // to it (an arm cut off at the shoulder by a striped sleeve); the others are dropped below.
  constexpr double kNearPieceFraction = 0.03;
  // Notches filled over this fraction of the person: clothes of the key's hue, said so.
  constexpr double kNotchFlagFraction = 0.005;
  std::vector<char> drawn = joined;
  cv::Rect box = pr;
  int nearPieces = 0;
  if (maxGap > 0) {
    const cv::Rect near(pr.x - maxGap, pr.y - maxGap, pr.width + 2 * maxGap,
                        pr.height + 2 * maxGap);
    for (size_t i = 1; i < joinable; ++i) {
      // Not specks: a piece of an arm at least.
      if (drawn[i] || blobs[i].area < kNearPieceFraction * personApprox ||
          (rects[i] & near).area() == 0) {
        continue;
      }
      drawn[i] = 1;
      box |= rects[i];
      ++nearPieces;
    }
  }

  // Pieces stacked above or below the person beyond the joining gap, in its columns: a head
  // cut off by a whole shirt of the key's colour (light blue or navy on a blue screen, side
  // views), which no band filling bridges. The person came apart; the tries below may join it.
  // Not what touches the image's border (a floor strip, a light or a rig at the screen's
  // edge) or stands further off than kFarPieceGap of the person's height.
  constexpr double kFarPieceGap = 0.75;
  int farPieces = 0;
  m.piecesBottom = box.br().y;
  for (size_t i = 1; i < blobs.size(); ++i) {
    if (drawn[i] || blobs[i].area < kNearPieceFraction * personApprox) continue;
    const cv::Rect& r = rects[i];
    int gap = 0;
    const bool onBorder = r.x <= 0 || r.y <= 0 || r.br().x >= bgr.cols || r.br().y >= bgr.rows;
    if (stacked(r, pr, &gap) && gap >= 0 && gap <= kFarPieceGap * pr.height && !onBorder) {
      ++farPieces;
      m.piecesBottom = std::max(m.piecesBottom, r.br().y);
    }
  }
  if (farPieces > 0) {
    out->flags |= kFlagCameApart;
    reasons.push_back(str("the person came apart: ", farPieces, " piece(s) above or below it "
                          "(the head?) cut off by clothes close to the screen's colour; only the "
                          "largest is kept; avoid clothes in or near the key's colour"));
  }

  // 4. The person's box: candidate pixels inside its outer border, clean-up.
  const int pad = o.morphRadiusPx + 2;
  const cv::Rect imageRect({0, 0}, bgr.size());
  const cv::Rect roi =
      cv::Rect(box.x - pad, box.y - pad, box.width + 2 * pad, box.height + 2 * pad) & imageRect;
  m.roiMask.create(roi.size(), CV_8U);
  m.roiMask.setTo(0);
  for (size_t i = 0; i < blobs.size(); ++i) {
    if (!drawn[i]) continue;
    // Blob i is drawn as value i + 1 (at most 255 pieces are told apart).
    const int value = static_cast<int>(i + 1);
    cv::drawContours(m.roiMask, m.contours, blobs[i].index, cv::Scalar(value), cv::FILLED,
                     cv::LINE_8, cv::noArray(), 0, -roi.tl());
  }
  cv::compare(m.cls(roi), 0, m.tmp, cv::CMP_GT);
  cv::bitwise_and(m.roiMask, m.tmp, m.roiMask);
  int bridged = 0;
  if (pieces > 1) {
    // Bridge the bands: down each column, a short run of background between two pieces.
    constexpr int kSideMargin = 3;
    auto pieceRect = [&](uint8_t v) { return v ? rects[v - 1u] : cv::Rect(); };
    for (int x = 0; x < m.roiMask.cols; ++x) {
      int lastY = -1;
      uint8_t lastPiece = 0;
      for (int y = 0; y < m.roiMask.rows; ++y) {
        const uint8_t v = m.roiMask.at<uint8_t>(y, x);
        if (!v) continue;
        // Only where both pieces are, a few pixels in from the sides of either: not across
        // the gap under an arm.
        const cv::Rect a = pieceRect(lastPiece), b = pieceRect(v);
        const bool inside = x + roi.x >= std::max(a.x, b.x) + kSideMargin &&
                            x + roi.x < std::min(a.br().x, b.br().x) - kSideMargin;
        if (lastPiece && v != lastPiece && joined[v - 1u] && joined[lastPiece - 1u] &&
            y - lastY - 1 <= maxGap && inside) {
          for (int r = lastY + 1; r < y; ++r) m.roiMask.at<uint8_t>(r, x) = 255;
          bridged += y - lastY - 1;
        }
        lastY = y;
        lastPiece = v;
      }
    }
  }
  cv::compare(m.roiMask, 0, m.roiMask, cv::CMP_GT);
  // Bands are looked for when the person is in pieces (stacked, or with pieces beside it).
  const bool bandsLikely = pieces > 1 || nearPieces > 0;
  const int banded = maxGap > 0 && bandsLikely ? fillBands(m.roiMask, maxGap, &m.tmp, &m.tmp2) : 0;
  if (bridged > 0 || banded > 0) {
    out->flags |= kFlagJoinedPieces;
    reasons.push_back(str("bands of the key's colour cut across the person (a belt or stripes "
                          "the colour of the screen?): ", bridged + banded,
                          " px filled; avoid clothes in the key's colour"));
  }
  if (o.morphRadiusPx > 0) {
    const int k = 2 * o.morphRadiusPx + 1;
    const cv::Mat se = cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k});
    cv::morphologyEx(m.roiMask, m.roiMask, cv::MORPH_OPEN, se);
    if (o.morphClose) cv::morphologyEx(m.roiMask, m.roiMask, cv::MORPH_CLOSE, se);
  }
  // Refinement passes; after the first, only around the pixels the previous one changed.
  for (int i = 0; i < o.refinePasses; ++i) {
    if (i == 0) {
      m.refineEdges(bgr, roi, nullptr, &m.changed);
    } else {
      if (cv::countNonZero(m.changed) == 0) break;
      cv::dilate(m.changed, m.focus, cv::Mat());
      m.refineEdges(bgr, roi, &m.focus, &m.changed);
    }
  }

  const int notches = m.fillDarkNotches(classes, roi, pr);
  if (notches >= kNotchFlagFraction * personApprox) {
    out->flags |= kFlagKeyLikeClothes;
    reasons.push_back(str("clothes of the key's hue, darker than the screen, at the outline (navy "
                          "on a blue screen?): ", notches, " px of notches filled; avoid "
                          "clothes in the key's colour"));
  }

  // 5. Outer border and enclosed holes.
  m.contours.clear();
  m.hierarchy.clear();
  cv::findContours(m.roiMask, m.contours, m.hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
  int outer = -1;
  double outerArea = -1;
  for (int i = 0; i < static_cast<int>(m.contours.size()); ++i) {
    if (m.hierarchy[i][3] >= 0) continue;
    const double a = cv::contourArea(m.contours[i]) + m.contours[i].size() / 2.0;
    if (a > outerArea) {
      outerArea = a;
      outer = i;
    }
  }
  if (outer < 0) {
    out->status = SegmentStatus::kNoPerson;
    out->reason = "no person: the clean-up removed the only blob";
    return;
  }
  cv::Mat dst = out->mask(roi);
  int outers = 0, dropped = 0;
  for (int i = 0; i < static_cast<int>(m.contours.size()); ++i) {
    if (m.hierarchy[i][3] >= 0) continue;
    ++outers;
    const double a = cv::contourArea(m.contours[i]) + m.contours[i].size() / 2.0;
    // Pieces the size of a forearm count: losing one is not a speck's worth. One that
    // stands on the floor as the person does is a prop or a second person next to it, not a
    // piece of it (the person's own legs are in the largest piece), and is simply left out.
    if (i == outer || a < kNearPieceFraction * outerArea) continue;
    const cv::Rect r = cv::boundingRect(m.contours[i]);
    const bool onTheFloor = std::abs(r.br().y + roi.y - pr.br().y) <= 0.05 * pr.height;
    if (!onTheFloor) ++dropped;
  }
  if (dropped > 0) {
    // The clean-up cut the person apart (thin links between its pieces, e.g. stripes of the
    // key's colour across the body): the largest piece is kept.
    out->flags |= kFlagCameApart;
    reasons.push_back(str("the person came apart into ", dropped + 1,
                          " pieces (stripes, sleeves or bands close to the screen's colour?): "
                          "only the largest is kept; avoid clothes in or near the key's colour"));
  }
  if (outers == 1) {
    m.roiMask.copyTo(dst);  // one piece: the mask is the person (and islands in its holes)
  } else {
    cv::drawContours(dst, m.contours, outer, cv::Scalar(255), cv::FILLED, cv::LINE_8);
    cv::bitwise_and(dst, m.roiMask, dst);
  }
  int filledHoles = 0, keptHoles = 0;
  for (int h = m.hierarchy[outer][2]; h >= 0; h = m.hierarchy[h][0]) {
    const cv::Rect hr = cv::boundingRect(m.contours[h]);
    m.tmp.create(hr.size(), CV_8U);
    m.tmp.setTo(0);
    cv::drawContours(m.tmp, m.contours, h, cv::Scalar(255), cv::FILLED, cv::LINE_8, cv::noArray(),
                     0, -hr.tl());
    // The hole's border pixels belong to the person: clear them from the hole region.
    for (const cv::Point& p : m.contours[h]) m.tmp.at<uint8_t>(p - hr.tl()) = 0;
    int n = 0, keyLike = 0;
    for (int y = 0; y < hr.height; ++y) {
      const uint8_t* t = m.tmp.ptr<uint8_t>(y);
      for (int x = 0; x < hr.width; ++x) {
        if (!t[x]) continue;
        ++n;
        if (m.alphaAt(bgr, roi.x + hr.x + x, roi.y + hr.y + y) == 0) ++keyLike;
      }
    }
    cv::Mat dh = dst(hr);
    if (n < o.maxFilledHoleAreaPx || keyLike < o.holeKeyFraction * n) {
      dh.setTo(255, m.tmp);
      ++filledHoles;
    } else {
      dh.setTo(0, m.tmp);
      ++keptHoles;
    }
  }

  // 6. Chain, box, area, flags.
  out->chain = std::move(m.contours[outer]);
  for (cv::Point& p : out->chain) p += roi.tl();
  // OpenCV's border following always gives a closed 8-connected chain; should it ever not,
  // the frame still gets its mask and says why the code is missing.
  if (auto code = encodeChain(out->chain)) {
    out->chainCode = std::move(*code);
  } else {
    reasons.push_back("the border chain is not 8-connected: no chain code");
  }
  out->bbox = cv::boundingRect(out->chain);
  out->area = cv::countNonZero(dst);
  out->status = SegmentStatus::kOk;
  out->flags &= ~uint32_t{kFlagEmpty};  // keeps the pieces' flags raised above
  std::string sides;
  if (touchesBorder(out->bbox, bgr.size(), &sides)) {
    out->flags |= kFlagTouchesBorder;
    reasons.push_back(str("the silhouette touches the image border (", sides, "): cut off"));
  }
  // Other large blobs: those not part of the person in the end.
  int others = 0;
  for (size_t i = 1; i < blobs.size(); ++i) {
    if (blobs[i].area < o.secondBlobFraction * personApprox) continue;
    int in = 0;
    for (const cv::Point& p : samples[i]) {  // on the blob's rim: within 2 px of the mask
      const cv::Rect near = cv::Rect(p.x - 2, p.y - 2, 5, 5) & imageRect;
      in += cv::countNonZero(out->mask(near)) > 0 ? 1 : 0;
    }
    if (2 * in < static_cast<int>(samples[i].size())) ++others;
  }
  if (others > 0) {
    out->flags |= kFlagSeveralBlobs;
    reasons.push_back(str(others, " other large blob(s) besides the person (>= ",
                          static_cast<int>(o.secondBlobFraction * 100), "% of its area)"));
  }
  const double frac = double(out->area) / (double(bgr.cols) * bgr.rows);
  if (frac < o.minAreaFraction || frac > o.maxAreaFraction) {
    out->flags |= kFlagImplausibleArea;
    reasons.push_back(str("implausible area: ", out->area, " px = ", frac * 100,
                          "% of the image (expected ", o.minAreaFraction * 100, "..",
                          o.maxAreaFraction * 100, "%)"));
  }
  out->reason = reasons.empty() ? "ok" : join(reasons, "; ");
  (void)filledHoles;
  (void)keptHoles;

  // 7. Optional products.
  if (o.computeAlpha) {
    out->alpha = cv::Mat::zeros(bgr.size(), CV_8U);
    for (int y = roi.y; y < roi.y + roi.height; ++y) {
      uint8_t* a = out->alpha.ptr<uint8_t>(y);
      for (int x = roi.x; x < roi.x + roi.width; ++x) a[x] = m.alphaAt(bgr, x, y);
    }
  }
  if (o.despill) {
    out->despilled = bgr.clone();
    if (!m.plateMode()) {
      const int k = 2 * o.despillRadiusPx + 1;
      cv::erode(dst, m.tmp2, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}), {-1, -1}, 1,
                cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::Mat band;
      cv::subtract(dst, m.tmp2, band);
      cv::Mat region = out->despilled(roi);
      despillInPlace(region, band, m.lutKey);
    }
  }
}

}  // namespace modelcap
