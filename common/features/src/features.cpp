#include "modelcap/features/features.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <climits>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "modelcap/core/strings.hpp"
#include "modelcap/segment/chain.hpp"

namespace modelcap {
namespace {

constexpr const char* kLandmarkNames[kLandmarkCount] = {
    "head_top", "l_hand_tip", "r_hand_tip", "l_foot",   "r_foot",
    "l_heel",   "r_heel",     "l_armpit",   "r_armpit", "crotch"};

// The border chain walked in the canonical order (on screen: from the head top to the
// image's left, down, along the bottom to the right and back up), starting at the head top.
struct Walk {
  std::vector<cv::Point> p;
  std::vector<int> orig;  // index of p[i] in the input chain

  int n() const { return static_cast<int>(p.size()); }
  int wrap(int i) const {
    const int k = n();
    return i >= 0 && i < k ? i : ((i % k) + k) % k;
  }
  const cv::Point& at(int i) const { return p[static_cast<size_t>(wrap(i))]; }
};

// The middle index of the run of walk indices around `i` (within [lo, hi]) where `same` holds.
template <typename Pred>
int runMiddle(const Walk& w, int i, int lo, int hi, Pred same) {
  int a = i, b = i;
  while (a - 1 >= lo && same(w.at(a - 1))) --a;
  while (b + 1 <= hi && same(w.at(b + 1))) ++b;
  return (a + b) / 2;
}

// Index in [lo, hi] (walk indices, may exceed n for wrapped spans) minimising score; the
// middle of a run of equal scores.
template <typename Score>
int argminOn(const Walk& w, int lo, int hi, Score score) {
  int best = lo;
  double bestScore = score(w.at(lo));
  for (int i = lo + 1; i <= hi; ++i) {
    const double s = score(w.at(i));
    if (s < bestScore) {
      bestScore = s;
      best = i;
    }
  }
  return runMiddle(w, best, lo, hi, [&](const cv::Point& q) { return score(q) == bestScore; });
}

cv::Point2d toD(const cv::Point& p) {
  return {static_cast<double>(p.x), static_cast<double>(p.y)};
}
cv::Point2d unit(cv::Point2d v) {
  const double n = std::hypot(v.x, v.y);
  return n > 1e-12 ? cv::Point2d(v.x / n, v.y / n) : cv::Point2d(0, 0);
}
double dot(cv::Point2d a, cv::Point2d b) {
  return a.x * b.x + a.y * b.y;
}

// The first and last columns of the mask's run in row y through column x; false (a, b
// untouched) when (x, y) is off the mask.
bool runAround(const cv::Mat& mask, int y, int x, int* first, int* last) {
  if (y < 0 || y >= mask.rows || x < 0 || x >= mask.cols) return false;
  const uint8_t* r = mask.ptr<uint8_t>(y);
  if (!r[x]) return false;
  int a = x, b = x;
  while (a > 0 && r[a - 1]) --a;
  while (b + 1 < mask.cols && r[b + 1]) ++b;
  *first = a;
  *last = b;
  return true;
}

// Width of the run of mask pixels in row y that contains (or is nearest to) column x.
int runWidthAt(const cv::Mat& mask, int y, int x) {
  if (y < 0 || y >= mask.rows) return 0;
  const uint8_t* r = mask.ptr<uint8_t>(y);
  x = std::clamp(x, 0, mask.cols - 1);
  if (!r[x]) {  // nearest mask pixel in the row
    int d = 1;
    for (; d < mask.cols; ++d) {
      if (x - d >= 0 && r[x - d]) {
        x -= d;
        break;
      }
      if (x + d < mask.cols && r[x + d]) {
        x += d;
        break;
      }
    }
    if (d == mask.cols) return 0;
  }
  int a = 0, b = 0;
  runAround(mask, y, x, &a, &b);
  return b - a + 1;
}

// Width of the background run in row y containing column x (0 when (x, y) is on the mask).
int gapWidthAt(const cv::Mat& mask, int y, int x) {
  if (y < 0 || y >= mask.rows || x < 0 || x >= mask.cols) return 0;
  const uint8_t* r = mask.ptr<uint8_t>(y);
  if (r[x]) return 0;
  int a = x, b = x;
  while (a > 0 && !r[a - 1]) --a;
  while (b + 1 < mask.cols && !r[b + 1]) ++b;
  return b - a + 1;
}

void addReason(ViewFeatures* out, const std::string& sentence) {
  if (out->reason.empty() || out->reason == "ok") {
    out->reason = sentence;
  } else {
    out->reason += " " + sentence;
  }
}

void setPoint(ViewFeatures* out, Landmark l, cv::Point2d px, double conf, bool found,
              int chainIndex) {
  FeaturePoint& f = out->point(l);
  f.pixel = px;
  f.confidence = conf;
  f.found = found;
  f.chainIndex = chainIndex;
}

// The mean centre of the mask's runs through the head in the rows 1 .. depth - 1 below its
// top point, each run followed from the previous one's centre; the top's own column when
// there are none (depth 0 or 1).
double headColumn(const cv::Mat& mask, cv::Point top, int depth) {
  double x = top.x, sum = 0;
  int n = 0;
  for (int y = top.y; y < top.y + depth && y < mask.rows; ++y) {
    int a = 0, b = 0;
    if (!runAround(mask, y, static_cast<int>(std::lround(x)), &a, &b)) break;
    x = 0.5 * (a + b);
    if (y > top.y) {
      sum += x;
      ++n;
    }
  }
  return n > 0 ? sum / n : top.x;
}

// Marks the pixels of the 4-connected components of `cutMask` (the mask cut along the arms'
// lines) that contain the seeds with their parts in `labels`; only inside `roi`, which holds
// the person. A seed off the mask marks nothing; of two seeds in one component (an arm that
// the cut did not separate) the later one's part wins. Each component is flood-filled from
// its seed, so only its own bounding box is visited.
void labelComponents(const cv::Mat& cutMask,
                     const std::vector<std::pair<cv::Point, BodyPart>>& seeds, const cv::Rect& roi,
                     cv::Mat* labels) {
  if (seeds.empty()) return;
  cv::Mat fill = cutMask(roi).clone();  // 255 on the mask; a filled component gets its mark
  uint8_t mark = 0;
  std::vector<std::pair<cv::Rect, BodyPart>> filled;  // in `fill`'s coordinates
  for (const auto& [seed, part] : seeds) {
    if (!roi.contains(seed)) continue;
    const cv::Point p = seed - roi.tl();
    const uint8_t v = fill.at<uint8_t>(p);
    if (v == 0) continue;  // off the mask
    if (v != 255) {        // in a component already filled: the later seed's part wins
      filled[static_cast<size_t>(v - 1)].second = part;
      continue;
    }
    cv::Rect box;
    cv::floodFill(fill, p, cv::Scalar(++mark), &box, cv::Scalar(0), cv::Scalar(0), 4);
    filled.push_back({box, part});
  }
  for (size_t k = 0; k < filled.size(); ++k) {
    const auto& [box, part] = filled[k];
    (*labels)(box + roi.tl())
        .setTo(static_cast<uint8_t>(part), fill(box) == static_cast<int>(k + 1));
  }
}

// The chain cut into runs of one part (labels at the chain points), in input-chain order.
void chainSpans(const std::vector<cv::Point>& chain, const cv::Mat& labels,
                std::vector<ChainSpan>* spans) {
  spans->clear();
  for (int i = 0; i < static_cast<int>(chain.size()); ++i) {
    const auto part = static_cast<BodyPart>(labels.at<uint8_t>(chain[static_cast<size_t>(i)]));
    if (spans->empty() || spans->back().part != part) {
      spans->push_back({part, i, i + 1});
    } else {
      spans->back().end = i + 1;
    }
  }
}

void finishLabels(const std::vector<cv::Point>& chain, const cv::Rect& roi, ViewFeatures* out) {
  std::array<int, 256> count{};  // a local histogram: the label writes cannot alias it
  const int x0 = roi.x, x1 = roi.br().x, y1 = roi.br().y;
  for (int y = roi.y; y < y1; ++y) {
    const uint8_t* l = out->labels.ptr<uint8_t>(y);
    for (int x = x0; x < x1; ++x) ++count[l[x]];
  }
  for (int k = 1; k < kBodyPartCount; ++k)
    out->partArea[static_cast<size_t>(k)] = count[static_cast<size_t>(k)];
  out->partArea[0] = 0;
  chainSpans(chain, out->labels, &out->spans);
}

// Labels by rows: head above neckY, shoulders to armpitY, torso to crotchY, `legs` below.
void labelByRows(const cv::Mat& mask, const PartLimits& lim, BodyPart legs, const cv::Rect& roi,
                 cv::Mat* labels) {
  // Bounds and limits in locals: the label writes (bytes) may alias anything, so the
  // compiler would reload them for every pixel.
  const int x0 = roi.x, x1 = roi.br().x, y1 = roi.br().y;
  const double neck = lim.neckY, armpit = lim.armpitY, crotch = lim.crotchY;
  for (int y = roi.y; y < y1; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    uint8_t* l = labels->ptr<uint8_t>(y);
    const auto part = static_cast<uint8_t>(y < neck     ? BodyPart::kHead
                                           : y < armpit ? BodyPart::kShoulders
                                           : y < crotch ? BodyPart::kTorso
                                                        : legs);
    for (int x = x0; x < x1; ++x) l[x] = m[x] ? part : l[x];
  }
}

// Limits from body proportions between the head top and the sole rows.
PartLimits proportionalLimits(double headTopY, double soleY, const FeatureOptions& o) {
  PartLimits lim;
  lim.headTopY = headTopY;
  lim.soleY = soleY;
  const double h = soleY - headTopY;
  lim.neckY = headTopY + o.neckFraction * h;
  lim.armpitY = headTopY + o.armpitFraction * h;
  lim.crotchY = headTopY + o.crotchFraction * h;
  return lim;
}

struct Prepared {
  cv::Mat mask;  // 0/255
  std::vector<cv::Point> chain;
  cv::Rect box;   // of the chain: every pixel of the person is inside
  cv::Mat image;  // the colour image (CV_8UC3, the mask's size) or empty
  int height = 0;
  double cx = 0;  // column of the body's axis (mask centroid)
};

// Checks and normalises the input; on failure fills `out` and returns false.
bool prepare(const ViewSilhouette& v, ViewFeatures* out, Prepared* pr) {
  out->view = v.view;
  out->role = v.role;
  out->reported = landmarksOf(v.role);
  out->flags = 0;
  out->reason.clear();
  out->points = {};
  out->spans.clear();
  out->partArea.fill(0);
  out->limits = {};
  out->arms = {};
  if (!v.hasPerson) {
    out->status = FeatureStatus::kNoPerson;
    out->reason = v.segmenterReason.empty()
                      ? std::string("the silhouette holds no person: nothing to detect")
                      : str("the segmenter found no person (", v.segmenterReason, ")");
    out->labels = v.mask.empty() ? cv::Mat() : cv::Mat::zeros(v.mask.size(), CV_8U);
    return false;
  }
  if (v.mask.empty() || v.mask.type() != CV_8U) {
    out->status = FeatureStatus::kBadInput;
    out->reason = "the silhouette mask is empty or not an 8-bit single-channel image";
    out->labels = cv::Mat();
    return false;
  }
  cv::compare(v.mask, 0, pr->mask, cv::CMP_GT);
  out->labels = cv::Mat::zeros(v.mask.size(), CV_8U);
  if (v.chain.empty()) {
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(pr->mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    size_t best = 0;
    double bestArea = -1;
    for (size_t i = 0; i < contours.size(); ++i) {
      const double a = cv::contourArea(contours[i]);
      if (a > bestArea) {
        bestArea = a;
        best = i;
      }
    }
    if (!contours.empty()) pr->chain = std::move(contours[best]);
  } else {
    pr->chain = v.chain;
  }
  if (pr->chain.empty() || cv::countNonZero(pr->mask) == 0) {
    out->status = FeatureStatus::kNoPerson;
    out->reason = "the silhouette mask is empty: nothing to detect";
    return false;
  }
  for (const cv::Point& p : pr->chain) {
    if (p.x < 0 || p.y < 0 || p.x >= pr->mask.cols || p.y >= pr->mask.rows ||
        !pr->mask.at<uint8_t>(p)) {
      out->status = FeatureStatus::kBadInput;
      out->reason = str("the border chain leaves the mask at (", p.x, ", ", p.y,
                        "): chain and mask do not belong together");
      return false;
    }
  }
  if (!isClosed8Connected(pr->chain)) {
    out->status = FeatureStatus::kBadInput;
    out->reason = "the border chain is not closed and 8-connected";
    return false;
  }
  if (!v.image.empty() && (v.image.type() != CV_8UC3 || v.image.size() != v.mask.size())) {
    addReason(out, str("The colour image given with the silhouette is ", v.image.cols, "x",
                       v.image.rows, " with ", v.image.channels(),
                       " channel(s), not an 8-bit BGR image of the mask's size (", v.mask.cols, "x",
                       v.mask.rows,
                       "), so it is not used: give the camera image the "
                       "silhouette was cut from."));
  } else {
    pr->image = v.image;
  }
  pr->box = cv::boundingRect(pr->chain);
  pr->height = pr->box.height;
  if (pr->height < 40 || pr->box.width < 8) {
    out->status = FeatureStatus::kNoPerson;
    out->reason = str("the silhouette is only ", pr->box.width, "x", pr->box.height,
                      " pixels: too small for a person's features (move closer or use a "
                      "higher resolution)");
    return false;
  }
  // Only the person's blob (holes of the mask are kept); the rest of the image is cleared.
  cv::Mat person = cv::Mat::zeros(pr->box.size(), CV_8U);
  cv::drawContours(person, std::vector<std::vector<cv::Point>>{pr->chain}, 0, cv::Scalar(255),
                   cv::FILLED, cv::LINE_8, cv::noArray(), INT_MAX, -pr->box.tl());
  cv::Mat only = cv::Mat::zeros(pr->mask.size(), CV_8U);
  cv::bitwise_and(pr->mask(pr->box), person, only(pr->box));
  pr->mask = only;
  const cv::Moments m = cv::moments(pr->mask(pr->box), true);
  pr->cx = m.m00 > 0 ? pr->box.x + m.m10 / m.m00 : pr->box.x + pr->box.width / 2.0;

  const bool border = v.touchesBorder || pr->box.x <= 0 || pr->box.y <= 0 ||
                      pr->box.br().x >= pr->mask.cols || pr->box.br().y >= pr->mask.rows;
  if (border) {
    out->flags |= kFeatureCutByBorder;
    addReason(out,
              "The person touches the image border, so features there may be cut off: "
              "frame the whole body with a margin.");
  }
  if (v.camera) {
    double angle = 0;
    const ViewRole nearest = viewRoleOf(*v.camera, &angle);
    if (angle > kMaxRoleAngleDeg) {
      out->flags |= kFeatureObliqueView;
      addReason(out, str("The camera looks ", static_cast<int>(std::lround(angle)),
                         " degrees away from the nearest orthogonal view (", toString(nearest),
                         "): the features assume front, back, left and right views of a "
                         "subject facing the front camera, so they may be wrong here."));
    }
  }
  if (v.severalBlobs) {
    out->flags |= kFeatureSeveralBlobs;
    addReason(out,
              "There are other large blobs besides the person (a second person or an object "
              "in front of the screen?): the features are those of the largest one.");
  }
  if (v.cameApart) {
    out->flags |= kFeatureInPieces | kFeatureKeyColouredClothes;
    addReason(out,
              "The person fell into pieces against the screen (clothes the colour of the "
              "screen?): the features are those of the largest piece, not of the whole "
              "person; wear clothes without the key's colour.");
  } else if (v.keyColouredClothes) {
    out->flags |= kFeatureKeyColouredClothes;
    addReason(out,
              "The person's clothes are close to the key's colour (a belt or stripes the "
              "colour of the screen, navy on a blue screen): the segmenter filled bands, "
              "keyed tighter or told them apart by brightness, so the outline may be off "
              "there; clothes without the key's colour give the best model.");
  }
  return true;
}

Walk canonicalWalk(const Prepared& pr, const FeatureOptions& o) {
  Walk w;
  const int n = static_cast<int>(pr.chain.size());
  const bool reverse = cv::contourArea(pr.chain, /*oriented=*/true) > 0;
  w.p.resize(static_cast<size_t>(n));
  w.orig.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const int j = reverse ? (n - i) % n : i;
    w.p[static_cast<size_t>(i)] = pr.chain[static_cast<size_t>(j)];
    w.orig[static_cast<size_t>(i)] = j;
  }
  // Head top: the highest chain point near the body's column (middle of its run).
  const double band = o.headBand * pr.height;
  int best = -1;
  for (int i = 0; i < n; ++i) {
    const cv::Point& q = w.p[static_cast<size_t>(i)];
    if (std::abs(q.x - pr.cx) > band) continue;
    if (best < 0 || q.y < w.p[static_cast<size_t>(best)].y) best = i;
  }
  if (best < 0) best = 0;
  const int top = w.p[static_cast<size_t>(best)].y;
  const int mid = runMiddle(w, best, best - n + 1, best + n - 1,
                            [&](const cv::Point& q) { return q.y == top; });
  std::rotate(w.p.begin(), w.p.begin() + w.wrap(mid), w.p.end());
  std::rotate(w.orig.begin(), w.orig.begin() + w.wrap(mid), w.orig.end());
  return w;
}

struct FootBlob {
  cv::Rect box;
  int area = 0;
};

// The blobs of the bottom band (feet), largest first, left to right for the two largest.
std::vector<FootBlob> footBlobs(const Prepared& pr, int bandTop) {
  const int y0 = std::max(bandTop, pr.box.y);
  const int y1 = pr.box.br().y;
  std::vector<FootBlob> blobs;
  if (y1 <= y0) return blobs;
  cv::Mat band = pr.mask(cv::Range(y0, y1), cv::Range(pr.box.x, pr.box.br().x));
  cv::Mat lab, stats, cents;
  const int k = cv::connectedComponentsWithStats(band, lab, stats, cents, 8, CV_32S);
  for (int i = 1; i < k; ++i) {
    FootBlob b;
    b.box = cv::Rect(stats.at<int>(i, cv::CC_STAT_LEFT) + pr.box.x,
                     stats.at<int>(i, cv::CC_STAT_TOP) + y0, stats.at<int>(i, cv::CC_STAT_WIDTH),
                     stats.at<int>(i, cv::CC_STAT_HEIGHT));
    b.area = stats.at<int>(i, cv::CC_STAT_AREA);
    blobs.push_back(b);
  }
  std::sort(blobs.begin(), blobs.end(),
            [](const FootBlob& a, const FootBlob& b) { return a.area > b.area; });
  // Keep blobs of at least a tenth of the largest (drops specks of a trouser hem).
  while (blobs.size() > 1 && blobs.back().area * 10 < blobs.front().area) blobs.pop_back();
  if (blobs.size() > 2) blobs.resize(2);
  if (blobs.size() == 2 && blobs[1].box.x < blobs[0].box.x) std::swap(blobs[0], blobs[1]);
  return blobs;
}

// Walk index of the lowest chain point inside `box` (the middle of its run), -1 if none.
int lowestIn(const Walk& w, const cv::Rect& box) {
  int best = -1;
  for (int i = 0; i < w.n(); ++i) {
    const cv::Point& q = w.at(i);
    if (!box.contains(q)) continue;
    if (best < 0 || q.y > w.at(best).y) best = i;
  }
  if (best < 0) return -1;
  const int y = w.at(best).y;
  return runMiddle(w, best, 0, w.n() - 1,
                   [&](const cv::Point& q) { return q.y == y && box.contains(q); });
}

// The thighs' top in front and back views, as the H-Anim thigh and pelvis segments of the
// studio's body model meet: how far above the crotch the legs begin (fraction of the
// stature) against u, a column's distance from the crotch's column over the body's
// half-width on that side just above the crotch (medians over 40 subjects). Seen from the
// front, the thigh's inner edge rises steeply from the crotch, runs near the hip joints'
// height and falls off at the outer hip. Seen from behind, the buttocks belong to the
// pelvis: the thighs begin lower, next to the gap even below the crotch's row. Rises <= 0
// are not scaled.
struct LegTopKnot {
  double u, rise;
};
constexpr LegTopKnot kFrontLegTop[] = {
    {0.00, 0.000}, {0.10, 0.005}, {0.20, 0.011}, {0.25, 0.016}, {0.30, 0.029}, {0.35, 0.045},
    {0.40, 0.065}, {0.45, 0.072}, {0.50, 0.079}, {0.55, 0.082}, {0.60, 0.084}, {0.70, 0.086},
    {0.80, 0.091}, {0.85, 0.090}, {0.90, 0.086}, {0.95, 0.060}, {1.00, 0.033}};
constexpr LegTopKnot kBackLegTop[] = {{0.10, -0.009}, {0.20, -0.005}, {0.30, 0.000}, {0.40, 0.008},
                                      {0.50, 0.022},  {0.60, 0.030},  {0.70, 0.033}, {0.80, 0.036},
                                      {0.90, 0.042},  {0.95, 0.045},  {1.00, 0.037}};

template <size_t N>
double legTopProfile(const LegTopKnot (&k)[N], double u) {
  if (u <= k[0].u) return k[0].rise;
  for (size_t i = 1; i < N; ++i) {
    if (u <= k[i].u)
      return k[i - 1].rise + (k[i].rise - k[i - 1].rise) * (u - k[i - 1].u) / (k[i].u - k[i - 1].u);
  }
  return k[N - 1].rise;
}

// The legs' top in pixels above the crotch's row, per column of the mask. Empty: a level
// split at the crotch's row.
struct LegTop {
  std::vector<float> risePx;  // per column
  double minRise = 0, maxRise = 0;
  double rise(int x) const { return risePx.empty() ? 0.0 : risePx[static_cast<size_t>(x)]; }
};

LegTop legTopAt(const cv::Mat& mask, cv::Point2d crotch, double H, bool back,
                const FeatureOptions& o) {
  LegTop t;
  const int cx = std::clamp(static_cast<int>(std::lround(crotch.x)), 0, mask.cols - 1);
  const int cy = static_cast<int>(std::lround(crotch.y));
  const int near = runWidthAt(mask, static_cast<int>(std::lround(crotch.y - 0.01 * H)), cx);
  const int hip =
      runWidthAt(mask, static_cast<int>(std::lround(crotch.y - o.legTopHipRow * H)), cx);
  const double base = back ? o.legTopScaleBack : o.legTopScale;
  const double gain = back ? o.legTopGainBack : o.legTopGain;
  const double scale =
      std::clamp(hip > 0 && near > 0 ? base + gain * (static_cast<double>(near) / hip - 1.0) : base,
                 o.legTopScaleMin, o.legTopScaleMax);
  // Half-widths on either side of the crotch's column, two rows above the crotch.
  int half[2] = {1, 1};
  const int yr = cy - 2;
  if (int a = 0, b = 0; runAround(mask, yr, cx, &a, &b)) {
    half[0] = std::max(1, cx - a);
    half[1] = std::max(1, b - cx);
  } else {
    const int w = runWidthAt(mask, yr, cx);
    half[0] = half[1] = std::max(1, w / 2);
  }
  t.risePx.resize(static_cast<size_t>(mask.cols));
  t.minRise = 1e9;
  t.maxRise = -1e9;
  for (int x = 0; x < mask.cols; ++x) {
    const double u = std::abs(x - crotch.x) / half[x < crotch.x ? 0 : 1];
    const double r = back ? legTopProfile(kBackLegTop, u) : legTopProfile(kFrontLegTop, u);
    const double px = (r > 0 ? scale * r : r) * H;
    t.risePx[static_cast<size_t>(x)] = static_cast<float>(px);
    t.minRise = std::min(t.minRise, px);
    t.maxRise = std::max(t.maxRise, px);
  }
  return t;
}

// Whether the gap under an apex ends in a flat hem (skirt, coat) rather than a crotch: the
// gap width just below the apex over the width further down.
// A hem is flat (the gap is nearly as wide one pixel under it as further down, where a
// crotch narrows to a rounded point) and the garment flares out beyond the legs on both
// sides at that row (the silhouette steps inwards just below it).
bool flatHem(const cv::Mat& mask, cv::Point apex, int height, double ratio) {
  const int d2 = std::max(6, static_cast<int>(std::lround(0.07 * height)));
  const int w1 = gapWidthAt(mask, apex.y + 1, apex.x);
  const int w2 = gapWidthAt(mask, apex.y + d2, apex.x);
  if (w2 <= 0 || w1 < 4 || static_cast<double>(w1) < ratio * w2) return false;
  // Outer extent of the silhouette around the apex column in a row.
  auto extent = [&](int y, int* lo, int* hi) {
    if (y < 0 || y >= mask.rows) return false;
    const uint8_t* r = mask.ptr<uint8_t>(y);
    int a = apex.x, b = apex.x;
    while (a > 0 && !r[a]) --a;  // to the left leg
    while (a > 0 && r[a - 1]) --a;
    while (b + 1 < mask.cols && !r[b]) ++b;
    while (b + 1 < mask.cols && r[b + 1]) ++b;
    *lo = a;
    *hi = b;
    return true;
  };
  int la = 0, ha = 0, lb = 0, hb = 0;
  const int below = std::max(3, static_cast<int>(std::lround(0.015 * height)));
  if (!extent(apex.y - 1, &la, &ha) || !extent(apex.y + below, &lb, &hb)) return false;
  const int step = std::max(2, static_cast<int>(std::lround(0.008 * height)));
  return lb - la >= step && ha - hb >= step;
}

}  // namespace

cv::Point2d partAxis(const cv::Mat& labels, BodyPart part, cv::Point2d hint, const cv::Rect& roi,
                     cv::Point2d* centroid) {
  double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  for (int y = roi.y; y < roi.br().y; ++y) {
    const uint8_t* l = labels.ptr<uint8_t>(y);
    for (int x = roi.x; x < roi.br().x; ++x) {
      if (l[x] != static_cast<uint8_t>(part)) continue;
      n += 1;
      sx += x;
      sy += y;
      sxx += static_cast<double>(x) * x;
      syy += static_cast<double>(y) * y;
      sxy += static_cast<double>(x) * y;
    }
  }
  if (n < 10) return unit(hint);
  const double mx = sx / n, my = sy / n;
  const double cxx = sxx / n - mx * mx, cyy = syy / n - my * my, cxy = sxy / n - mx * my;
  const double angle = 0.5 * std::atan2(2 * cxy, cxx - cyy);
  cv::Point2d a(std::cos(angle), std::sin(angle));
  if (dot(a, hint) < 0) a = -a;
  *centroid = {mx, my};
  return a;
}

namespace {

// Half a pixel outwards: the mask marks pixels whose centre the body covers, so its true
// boundary lies half a pixel beyond the border pixels, towards the background.
cv::Point2d onBoundary(const cv::Point& p, cv::Point2d outward) {
  return toD(p) + 0.5 * unit(outward);
}

// The head top (index 0 of the walk; estimated where the image cuts the head) and the
// body's column below it. Returns the top's pixel.
cv::Point setHeadTop(const Prepared& pr, const Walk& w, const FeatureOptions& o,
                     ViewFeatures* out) {
  const cv::Point head = w.at(0);
  const bool cut = head.y <= 0;
  setPoint(out, Landmark::kHeadTop, onBoundary(head, {0, -1}), cut ? o.estimatedConfidence : 0.95,
           !cut, w.orig[0]);
  out->bodyColumn =
      headColumn(pr.mask, head, static_cast<int>(std::lround(o.headCapDepth * pr.height)));
  return head;
}

}  // namespace

const char* toString(ViewRole role) {
  switch (role) {
    case ViewRole::kFront:
      return "front";
    case ViewRole::kBack:
      return "back";
    case ViewRole::kLeft:
      return "left";
    case ViewRole::kRight:
      return "right";
  }
  return "?";
}

Result<ViewRole> parseViewRole(std::string_view text) {
  for (ViewRole r : {ViewRole::kFront, ViewRole::kBack, ViewRole::kLeft, ViewRole::kRight}) {
    if (text == toString(r)) return r;
  }
  return invalidArgument(str("unknown view role '", text, "': use front, back, left or right"));
}

ViewRole viewRoleOf(const Camera& camera, double* angleDeg) {
  // The camera's optical axis in the world; the front camera looks along -Z at the subject.
  const Eigen::Vector3d axis = camera.viewDirection().normalized();
  const std::pair<ViewRole, Eigen::Vector3d> dirs[] = {
      {ViewRole::kFront, {0, 0, -1}},
      {ViewRole::kBack, {0, 0, 1}},
      {ViewRole::kLeft, {-1, 0, 0}},
      {ViewRole::kRight, {1, 0, 0}},
  };
  ViewRole best = ViewRole::kFront;
  double bestCos = -2;
  for (const auto& [role, d] : dirs) {
    const double c = axis.dot(d);
    if (c > bestCos) {
      bestCos = c;
      best = role;
    }
  }
  if (angleDeg) *angleDeg = std::acos(std::clamp(bestCos, -1.0, 1.0)) * 180.0 / M_PI;
  return best;
}

bool subjectLeftOnImageRight(ViewRole role) {
  return role == ViewRole::kFront;
}

const char* toString(BodyPart part) {
  switch (part) {
    case BodyPart::kNone:
      return "none";
    case BodyPart::kHead:
      return "head";
    case BodyPart::kShoulders:
      return "shoulders";
    case BodyPart::kTorso:
      return "torso";
    case BodyPart::kLeftArm:
      return "l_arm";
    case BodyPart::kRightArm:
      return "r_arm";
    case BodyPart::kLeftLeg:
      return "l_leg";
    case BodyPart::kRightLeg:
      return "r_leg";
  }
  return "?";
}

const char* toString(Landmark landmark) {
  return kLandmarkNames[static_cast<int>(landmark)];
}

std::optional<Landmark> parseLandmark(std::string_view name) {
  for (int i = 0; i < kLandmarkCount; ++i) {
    if (name == kLandmarkNames[i]) return static_cast<Landmark>(i);
  }
  return std::nullopt;
}

std::vector<Landmark> landmarksOf(ViewRole role) {
  using L = Landmark;
  switch (role) {
    case ViewRole::kFront:
      return {L::kHeadTop,   L::kLeftHandTip, L::kRightHandTip, L::kLeftFoot,
              L::kRightFoot, L::kLeftArmpit,  L::kRightArmpit,  L::kCrotch};
    case ViewRole::kBack:
      return {L::kHeadTop,   L::kLeftHandTip, L::kRightHandTip, L::kLeftHeel,
              L::kRightHeel, L::kLeftArmpit,  L::kRightArmpit,  L::kCrotch};
    case ViewRole::kLeft:
      return {L::kHeadTop, L::kLeftFoot, L::kLeftHeel};
    case ViewRole::kRight:
      return {L::kHeadTop, L::kRightFoot, L::kRightHeel};
  }
  return {};
}

const char* toString(FeatureStatus status) {
  switch (status) {
    case FeatureStatus::kOk:
      return "ok";
    case FeatureStatus::kPartial:
      return "partial";
    case FeatureStatus::kNoPerson:
      return "no_person";
    case FeatureStatus::kBadInput:
      return "bad_input";
  }
  return "?";
}

Status FeatureOptions::validate() const {
  auto frac = [](double v, const char* name, double lo, double hi) -> Status {
    if (!(v > lo && v < hi)) {
      return invalidArgument(str("features: ", name, " = ", v, " must be in (", lo, ", ", hi, ")"));
    }
    return Status::ok();
  };
  for (auto s : {frac(footBand, "foot_band", 0.0, 0.3),
                 frac(headBand, "head_band", 0.0, 1.0),
                 frac(headCapDepth, "head_cap_depth", -0.01, 0.2),
                 frac(minArmGap, "min_arm_gap", 0.0, 0.5),
                 frac(minCrotchGap, "min_crotch_gap", 0.0, 0.5),
                 frac(hemRatio, "hem_ratio", 0.0, 1.0),
                 frac(minCrotchHeight, "min_crotch_height", 0.0, 1.0),
                 frac(armDepthRatio, "arm_depth_ratio", 0.2, 5.0),
                 frac(handLength, "hand_length", 0.0, 0.5),
                 frac(handBreadth, "hand_breadth", 0.0, 0.5),
                 frac(farFootBand, "far_foot_band", 0.0, 0.3),
                 frac(liftedFootBand, "lifted_foot_band", 0.0, 0.5),
                 frac(strideGap, "stride_gap", 0.0, 1.0),
                 frac(legTopHipRow, "leg_top_hip_row", 0.0, 0.3),
                 frac(armCapRatio, "arm_cap_ratio", -0.01, 2.0),
                 frac(handForward, "hand_forward", -0.1, 0.1),
                 frac(farFootMargin, "far_foot_margin", -0.01, 0.1),
                 frac(farFootLift, "far_foot_lift", 0.0, 0.1),
                 frac(legRise, "leg_rise", -0.01, 0.3),
                 frac(legRiseBack, "leg_rise_back", -0.01, 0.3),
                 frac(hiddenLegTop, "hidden_leg_top", 0.0, 1.0),
                 frac(neckFraction, "neck_fraction", 0.0, 0.5),
                 frac(armpitFraction, "armpit_fraction", 0.0, 1.0),
                 frac(crotchFraction, "crotch_fraction", 0.0, 1.0),
                 frac(estimatedConfidence, "estimated_confidence", 0.0, 0.5)}) {
    if (!s.isOk()) return s;
  }
  if (!(legTopScaleMin > 0 && legTopScaleMin <= legTopScaleMax && legTopScaleMax < 5)) {
    return invalidArgument(str("features: leg_top_scale_min (", legTopScaleMin,
                               ") and leg_top_scale_max (", legTopScaleMax,
                               ") must satisfy 0 < min <= max < 5"));
  }
  for (double v : {legTopScale, legTopScaleBack, legTopGain, legTopGainBack}) {
    if (!(std::abs(v) < 50)) {
      return invalidArgument(
          str("features: leg_top_scale, leg_top_gain and their _back "
              "versions must be finite and within +-50 (got ",
              v, ")"));
    }
  }
  if (armEdgeSearch < 0 || armEdgeSearch > 20) {
    return invalidArgument(str("features: arm_edge_search = ", armEdgeSearch,
                               " must be in 0..20 pixels (0: do not use the colour image)"));
  }
  if (!(armEdgeBrighter >= 0 && armEdgeBrighter <= 1)) {
    return invalidArgument(str("features: arm_edge_brighter = ", armEdgeBrighter,
                               " must be in [0, 1] (1: either side of a step may be darker)"));
  }
  if (armEdgeMin < 0 || !(armEdgePrior >= 0) || !(armEdgeBend >= 0)) {
    return invalidArgument(str("features: arm_edge_min (", armEdgeMin, "), arm_edge_prior (",
                               armEdgePrior, ") and arm_edge_bend (", armEdgeBend,
                               ") must not be negative"));
  }
  if (!(neckFraction < armpitFraction && armpitFraction < crotchFraction)) {
    return invalidArgument(
        "features: the proportions must satisfy neck_fraction < armpit_fraction < "
        "crotch_fraction");
  }
  return Status::ok();
}

FeatureDetector::FeatureDetector(const FeatureOptions& options) : options_(options) {
  const Status s = options_.validate();
  MC_CHECK(s.isOk(), s.message());
}

namespace {

// Front and back views.
void detectFrontBack(const FeatureOptions& o, const Prepared& pr, ViewFeatures* out) {
  const Walk w = canonicalWalk(pr, o);
  const int n = w.n();
  const double H = pr.height;
  const bool leftIsImageRight = subjectLeftOnImageRight(out->role);
  const bool back = out->role == ViewRole::kBack;
  const Landmark footL = back ? Landmark::kLeftHeel : Landmark::kLeftFoot;
  const Landmark footR = back ? Landmark::kRightHeel : Landmark::kRightFoot;
  // Image sides A (left of the image) and B (right), mapped to the subject's sides.
  const Landmark handA = leftIsImageRight ? Landmark::kRightHandTip : Landmark::kLeftHandTip;
  const Landmark handB = leftIsImageRight ? Landmark::kLeftHandTip : Landmark::kRightHandTip;
  const Landmark pitA = leftIsImageRight ? Landmark::kRightArmpit : Landmark::kLeftArmpit;
  const Landmark pitB = leftIsImageRight ? Landmark::kLeftArmpit : Landmark::kRightArmpit;
  const Landmark footA = leftIsImageRight ? footR : footL;
  const Landmark footB = leftIsImageRight ? footL : footR;
  const BodyPart armA = leftIsImageRight ? BodyPart::kRightArm : BodyPart::kLeftArm;
  const BodyPart armB = leftIsImageRight ? BodyPart::kLeftArm : BodyPart::kRightArm;
  const BodyPart legA = leftIsImageRight ? BodyPart::kRightLeg : BodyPart::kLeftLeg;
  const BodyPart legB = leftIsImageRight ? BodyPart::kLeftLeg : BodyPart::kRightLeg;
  const char* sideA = leftIsImageRight ? "right" : "left";
  const char* sideB = leftIsImageRight ? "left" : "right";
  const double est = o.estimatedConfidence;
  auto origIndex = [&](int i) { return w.orig[static_cast<size_t>(w.wrap(i))]; };

  const cv::Point head = setHeadTop(pr, w, o, out);
  const double sole = pr.box.br().y - 1;

  // Feet: the blobs of the bottom band; when it holds one, a foot may be off the ground
  // (walking, a step): the blobs of a band up to the knees, each foot the lowest point of its
  // own.
  const int bandTop = static_cast<int>(std::floor(sole - o.footBand * H));
  auto blobs = footBlobs(pr, bandTop);
  bool footLifted = false;
  if (blobs.size() == 1) {
    auto taller = footBlobs(pr, static_cast<int>(std::floor(sole - o.liftedFootBand * H)));
    if (taller.size() == 2) {
      blobs = std::move(taller);
      footLifted = true;
    }
  }
  int iFootA = -1, iFootB = -1;
  bool legsApart = blobs.size() == 2;
  if (legsApart) {
    iFootA = lowestIn(w, blobs[0].box);
    iFootB = lowestIn(w, blobs[1].box);
    legsApart = iFootA > 0 && iFootB > iFootA;
  }
  footLifted = footLifted && legsApart;
  if (footLifted) {
    addReason(out,
              "One foot is off the ground (a step?): the feet are the lowest points of the two "
              "legs; for the avatar stand on both feet in the capture pose.");
  }
  if (!legsApart) {
    // One blob: the feet together. Take its lower corners as estimates.
    int lo = -1, hi = -1;
    for (int i = 0; i < n; ++i) {
      if (w.at(i).y < bandTop) continue;
      if (lo < 0 || w.at(i).x < w.at(lo).x) lo = i;
      if (hi < 0 || w.at(i).x > w.at(hi).x) hi = i;
    }
    iFootA = lo;
    iFootB = hi;
  }
  const bool feetCut = sole >= pr.mask.rows - 1;
  auto footConf = [&](bool ok) { return ok && !feetCut ? 0.9 : est; };
  setPoint(out, footA, onBoundary(w.at(iFootA), {0, 1}), footConf(legsApart), legsApart && !feetCut,
           origIndex(iFootA));
  setPoint(out, footB, onBoundary(w.at(iFootB), {0, 1}), footConf(legsApart), legsApart && !feetCut,
           origIndex(iFootB));

  // Hands: the lateral extremes above the foot band, on each side of the feet on the walk.
  int iHandA = -1, iHandB = -1;
  for (int i = 1; i < n; ++i) {
    const cv::Point& q = w.at(i);
    if (q.y >= bandTop) continue;
    if (i < std::max(iFootA, 1) && (iHandA < 0 || q.x < w.at(iHandA).x)) iHandA = i;
    if (i > iFootB && (iHandB < 0 || q.x > w.at(iHandB).x)) iHandB = i;
  }
  bool plausible =
      iHandA > 0 && iHandB > 0 && iHandA < iFootA && iFootA <= iFootB && iFootB < iHandB;
  if (!plausible) {
    out->flags |= kFeatureImplausibleShape;
    addReason(out,
              "The silhouette's extremities are not in the order of a standing person (head, "
              "hand, foot, foot, hand around the border): stand upright facing the camera in "
              "the capture pose.");
    out->status = FeatureStatus::kPartial;
    // Fall back to rows from proportions only.
    out->limits = proportionalLimits(head.y - 0.5, sole + 0.5, o);
    labelByRows(pr.mask, out->limits, BodyPart::kTorso, pr.box, &out->labels);
    return;
  }
  iHandA = runMiddle(w, iHandA, 1, iFootA - 1,
                     [&](const cv::Point& q) { return q.x == w.at(iHandA).x; });
  iHandB = runMiddle(w, iHandB, iFootB + 1, n - 1,
                     [&](const cv::Point& q) { return q.x == w.at(iHandB).x; });

  // Armpits: deepest point of the gap between arm and torso, along the gap's bisector.
  struct Pit {
    bool found = false;
    cv::Point2d px;
    int index = -1;
    cv::Point2d armDir;
  };
  // Arms level or raised (a T-pose, a wave): the hand is not below the gap's top, so the
  // gap's apex is instead the stretch's deepest point under the chord from the hand to the
  // foot, on the body's side of it, above the waist; a gap at least minArmGap x H deep.
  auto deepestUnderChord = [&](int iHand, int iFoot, int lo, int hi) {
    const cv::Point2d a = toD(w.at(iHand)), f = toD(w.at(iFoot));
    const cv::Point2d chord = f - a;
    const double len = std::hypot(chord.x, chord.y);
    if (len < 1) return -1;
    const auto cross = [&](const cv::Point2d& q) { return (chord.x * (q.y - a.y) - chord.y * (q.x - a.x)) / len; };
    const double inside = cross(cv::Point2d(pr.cx, 0.5 * (a.y + f.y))) >= 0 ? 1.0 : -1.0;
    const double waistY = head.y + o.armpitSearchFraction * (sole - head.y);
    int best = -1;
    double bestDepth = o.minArmGap * H;
    for (int i = lo; i <= hi; ++i) {
      const cv::Point2d q = toD(w.at(i));
      if (q.y > waistY) continue;
      const double d = inside * cross(q);
      if (d > bestDepth) {
        bestDepth = d;
        best = i;
      }
    }
    return best;
  };
  auto findPit = [&](int iHand, int lo, int hi, int iFoot) {
    Pit pit;
    int i0 = argminOn(w, lo, hi, [](const cv::Point& q) { return q.y; });
    const cv::Point2d hand = toD(w.at(iHand));
    const double depth = hand.y - w.at(i0).y;
    const bool atEnd = std::abs(i0 - iHand) <= 2;
    if (atEnd || depth < o.minArmGap * H) {
      // A hand raised above the shoulders has no gap of the capture pose's kind to find.
      if (hand.y < head.y + o.armpitChordHandFraction * (sole - head.y)) return pit;
      i0 = deepestUnderChord(iHand, iFoot, lo, hi);
      if (i0 < 0 || std::abs(i0 - iHand) <= 2) return pit;
    }
    pit.armDir = unit(hand - toD(w.at(i0)));
    const cv::Point2d b = unit(cv::Point2d(0, 1) + pit.armDir);  // opens down the gap
    const cv::Point2d apex0 = toD(w.at(i0));
    const double radius = 0.1 * H;
    const int i1 = argminOn(w, lo, hi, [&](const cv::Point& q) {
      const cv::Point2d d = toD(q) - apex0;
      if (dot(d, d) > radius * radius) return 1e18;
      return dot(toD(q), b);
    });
    pit.found = true;
    pit.index = i1;
    pit.px = onBoundary(w.at(i1), b);
    return pit;
  };
  Pit pa = findPit(iHandA, iHandA + 1, iFootA - 1, iFootA);
  Pit pb = findPit(iHandB, iFootB + 1, iHandB - 1, iFootB);
  const double armpitEstY = head.y + o.armpitFraction * (sole - head.y);
  auto reportPit = [&](const Pit& p, Landmark l, const char* side, int iHand) {
    if (p.found) {
      setPoint(out, l, p.px, 0.9, true, origIndex(p.index));
      return;
    }
    out->flags |= kFeatureNoArmpitGap;
    if (w.at(iHand).y < armpitEstY) {
      addReason(out, str("The ", side,
                         " arm is raised (its hand is above the armpits), so that armpit is "
                         "estimated: for the avatar hold the arms about 40 degrees away from "
                         "the body, hands below the shoulders (the capture pose)."));
    } else {
      addReason(out, str("No gap between the ", side,
                         " arm and the torso, so that armpit is estimated: hold the arms about "
                         "40 degrees away from the body (the capture pose)."));
    }
    // Estimate: at the proportional height, on the torso's side of the hand column.
    const double x = 0.5 * (pr.cx + w.at(iHand).x);
    setPoint(out, l, {x, armpitEstY}, est, false, -1);
  };
  reportPit(pa, pitA, sideA, iHandA);
  reportPit(pb, pitB, sideB, iHandB);

  // Crotch: apex of the gap between the legs.
  bool crotchFound = false;
  int iCrotch = -1;
  if (legsApart) {
    iCrotch = argminOn(w, iFootA + 1, iFootB - 1, [](const cv::Point& q) { return q.y; });
    const double depth = std::min(w.at(iFootA).y, w.at(iFootB).y) - w.at(iCrotch).y;
    if (depth >= o.minCrotchGap * H) {
      // No one's crotch is this low (the inseam is 0.43..0.5 of the stature): a hem.
      const bool low = sole - w.at(iCrotch).y < o.minCrotchHeight * H;
      if (low || flatHem(pr.mask, w.at(iCrotch) + cv::Point(0, 1), pr.height, o.hemRatio)) {
        out->flags |= kFeatureNoCrotchGap;
        addReason(out, str("The gap between the legs ends in a flat hem at row ", w.at(iCrotch).y,
                           " (a skirt or a long coat?), so the crotch is hidden and estimated "
                           "from body proportions: the hip and knee joints will be less "
                           "accurate; trousers or shorts give the best model."));
      } else {
        crotchFound = true;
      }
    }
  }
  if (crotchFound) {
    setPoint(out, Landmark::kCrotch, onBoundary(w.at(iCrotch), {0, 1}), 0.9, true,
             origIndex(iCrotch));
  } else {
    if (!(out->flags & kFeatureNoCrotchGap)) {
      out->flags |= kFeatureNoCrotchGap;
      addReason(out,
                "No gap between the legs, so the crotch is estimated from body proportions: "
                "stand with the feet apart (about shoulder width).");
    }
    setPoint(out, Landmark::kCrotch, {pr.cx, head.y + o.crotchFraction * (sole - head.y)}, est,
             false, -1);
  }

  // Neck: the narrowest row between the head and the shoulders.
  const double pitY = 0.5 * (out->point(pitA).pixel.y + out->point(pitB).pixel.y);
  const int y0 = head.y + static_cast<int>(0.06 * H);
  const int y1 = static_cast<int>(pitY - 0.03 * H);
  int neckRow = static_cast<int>(head.y + o.neckFraction * (sole - head.y));
  int bestWidth = 1 << 30;
  for (int y = y0; y <= y1; ++y) {
    const int wdt = runWidthAt(pr.mask, y, head.x);
    if (wdt < bestWidth) {
      bestWidth = wdt;
      neckRow = y;
    }
  }
  // The neck's base: down from the narrowest row while the width stays near the minimum
  // (the H-Anim head and neck segments end where the shoulders begin).
  if (bestWidth < (1 << 30)) {
    const int grow = std::max(2, static_cast<int>(std::lround(0.15 * bestWidth)));
    while (neckRow + 1 <= y1 && runWidthAt(pr.mask, neckRow + 1, head.x) <= bestWidth + grow) {
      ++neckRow;
    }
  }

  PartLimits& lim = out->limits;
  lim.headTopY = out->point(Landmark::kHeadTop).pixel.y;
  lim.neckY = neckRow + 0.5;
  lim.armpitY = pitY;
  lim.crotchY = out->point(Landmark::kCrotch).pixel.y;
  lim.soleY = sole + 0.5;

  // Parts: rows first, then the arms cut off through their armpits, then the legs split.
  labelByRows(pr.mask, lim, BodyPart::kTorso, pr.box, &out->labels);
  // Legs: below the thighs' top (legTopAt), split at the crotch's column. Under a skirt or
  // coat (crotch estimated) the split is level, as the garment hides the thighs.
  const cv::Point2d crotchPx = out->point(Landmark::kCrotch).pixel;
  const double legSplitY =
      crotchFound || !legsApart ? crotchPx.y : head.y + o.hiddenLegTop * (sole - head.y);
  const LegTop top = crotchFound ? legTopAt(pr.mask, crotchPx, H, back, o) : LegTop{};
  const int bx0 = pr.box.x, bx1 = pr.box.br().x, by1 = pr.box.br().y;
  const auto partA = static_cast<uint8_t>(legA), partB = static_cast<uint8_t>(legB);
  const int legTop = std::max(pr.box.y, static_cast<int>(std::floor(legSplitY - top.maxRise)));
  for (int y = legTop; y < by1; ++y) {
    const double d = legSplitY - y;  // how far the row is above the split
    const uint8_t* m = pr.mask.ptr<uint8_t>(y);
    uint8_t* l = out->labels.ptr<uint8_t>(y);
    const bool whole = d <= top.minRise;  // every column of the row is a leg's
    for (int x = bx0; x < bx1; ++x) {
      if (!m[x] || (!whole && d > top.rise(x))) continue;
      l[x] = x < crotchPx.x ? partA : partB;
    }
  }
  // The arms are cut off below the neck, so the head never joins them.
  cv::Mat cut = pr.mask.clone();
  if (lim.neckY > 0) cut.rowRange(0, std::min(cut.rows, static_cast<int>(lim.neckY))).setTo(0);
  cv::Point2d roots[2], tops[2];
  auto cutArm = [&](const Pit& p, cv::Point2d* root, cv::Point2d* top) {
    if (!p.found) return;
    // From the armpit up to the top of the shoulder, between straight up and the
    // continuation of the arm's inner edge: the deltoid belongs to the arm, as the H-Anim
    // upper-arm segment has it.
    const cv::Point2d across = unit(cv::Point2d(0, -1) - p.armDir);
    cv::Point2d q = p.px;
    const double step = 0.5;
    cv::Point last(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    for (double s = 0; s < 0.4 * H; s += step) {
      q = p.px + s * across;
      const cv::Point c(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
      if (c.x < 0 || c.y < 0 || c.x >= cut.cols || c.y >= cut.rows) break;
      if (s > 2 && !pr.mask.at<uint8_t>(c)) break;
      last = c;
    }
    cv::line(
        cut,
        cv::Point(static_cast<int>(std::lround(p.px.x)), static_cast<int>(std::lround(p.px.y))),
        last, cv::Scalar(0), 1, cv::LINE_8);
    *root = 0.5 * (p.px + toD(last));
    *top = toD(last);
  };
  cutArm(pa, &roots[0], &tops[0]);
  cutArm(pb, &roots[1], &tops[1]);
  std::vector<std::pair<cv::Point, BodyPart>> seeds;
  if (pa.found) seeds.push_back({w.at(iHandA), armA});
  if (pb.found) seeds.push_back({w.at(iHandB), armB});
  labelComponents(cut, seeds, pr.box, &out->labels);
  if (!pa.found || !pb.found) {
    // No gap: the arm lies on the torso; label the columns beyond the armpit estimate.
    auto columns = [&](const Pit& p, Landmark pit, BodyPart arm, bool imageLeft) {
      if (p.found) return;
      const double x = out->point(pit).pixel.x;
      for (int y = static_cast<int>(lim.neckY); y < static_cast<int>(lim.crotchY); ++y) {
        if (y < 0 || y >= pr.mask.rows) continue;
        const uint8_t* m = pr.mask.ptr<uint8_t>(y);
        uint8_t* l = out->labels.ptr<uint8_t>(y);
        for (int c = pr.box.x; c < pr.box.br().x; ++c) {
          if (m[c] && (imageLeft ? c < x : c > x)) l[c] = static_cast<uint8_t>(arm);
        }
      }
    };
    columns(pa, pitA, armA, true);
    columns(pb, pitB, armB, false);
  }

  // Hand tips: the farthest chain point along the arm's principal axis.
  auto refineHand = [&](const Pit& p, int iHand, int lo, int hi, BodyPart arm, Landmark l) {
    cv::Point2d centroid = toD(w.at(iHand));
    const cv::Point2d hint =
        p.found ? p.armDir : unit(toD(w.at(iHand)) - cv::Point2d(pr.cx, w.at(iHand).y));
    const cv::Point2d axis = p.found ? partAxis(out->labels, arm, hint, pr.box, &centroid) : hint;
    const cv::Point2d rough = toD(w.at(iHand));
    const double radius = 0.08 * H;
    const int i1 = argminOn(w, lo, hi, [&](const cv::Point& q) {
      const cv::Point2d d = toD(q) - rough;
      if (dot(d, d) > radius * radius) return 1e18;
      return -dot(toD(q), axis);
    });
    setPoint(out, l, onBoundary(w.at(i1), axis), p.found ? 0.9 : 0.6, true, origIndex(i1));
  };
  refineHand(pa, iHandA, 1, iFootA - 1, armA, handA);
  refineHand(pb, iHandB, iFootB + 1, n - 1, armB, handB);
  // The arm's thickness across its axis, from the label image.
  auto across = [&](cv::Point2d c, cv::Point2d dir, BodyPart arm) {
    const cv::Point2d nrm(-dir.y, dir.x);
    int count = 0;
    for (int sgn : {-1, 1}) {
      for (double t = sgn > 0 ? 0.0 : 1.0; t < 0.3 * H; t += 1.0) {
        const cv::Point2d q = c + sgn * t * nrm;
        const cv::Point qi(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
        if (qi.x < 0 || qi.y < 0 || qi.x >= out->labels.cols || qi.y >= out->labels.rows ||
            out->labels.at<uint8_t>(qi) != static_cast<uint8_t>(arm)) {
          break;
        }
        ++count;
      }
    }
    return 0.5 * count;
  };
  auto armAxis = [&](const Pit& p, const cv::Point2d& root, const cv::Point2d& top, BodyPart arm,
                     Landmark hand) {
    ArmAxis a;
    if (!p.found) return a;
    a.top = top;
    a.root = root;
    a.tip = out->point(hand).pixel;
    const cv::Point2d d = a.tip - a.root;
    const double len = std::hypot(d.x, d.y);
    if (len < 4) return a;
    for (int k = 0; k < kArmProfile; ++k) {
      // The last sample sits a little short of the tip, across the hand.
      const double t = std::clamp(static_cast<double>(k) / (kArmProfile - 1), 0.07, 0.93);
      a.halfWidthPx[static_cast<size_t>(k)] = across(a.root + t * d, unit(d), arm);
    }
    a.valid = true;
    return a;
  };
  const size_t ia = leftIsImageRight ? 1 : 0;  // image-left arm: the subject's right in front
  out->arms[ia] = armAxis(pa, roots[0], tops[0], armA, handA);
  out->arms[1 - ia] = armAxis(pb, roots[1], tops[1], armB, handB);
}

// A side view's near foot: its toe and heel landmarks.
Landmark nearToe(ViewRole role) {
  return role == ViewRole::kLeft ? Landmark::kLeftFoot : Landmark::kRightFoot;
}
Landmark nearHeel(ViewRole role) {
  return role == ViewRole::kLeft ? Landmark::kLeftHeel : Landmark::kRightHeel;
}

// +1 when a side view's subject faces the image's +x (from the near heel to its toe), else -1.
double forwardOnImage(const ViewFeatures& f) {
  return f.point(nearToe(f.role)).pixel.x >= f.point(nearHeel(f.role)).pixel.x ? 1.0 : -1.0;
}

// Left and right views: head top, the near foot's toe and heel; limits from proportions
// (replaced by transferred ones in detect()).
void detectSide(const FeatureOptions& o, const Prepared& pr, const Camera* camera,
                ViewFeatures* out) {
  const Walk w = canonicalWalk(pr, o);
  const double H = pr.height;
  setHeadTop(pr, w, o, out);
  const double sole = pr.box.br().y - 1;
  // The capture pose has the legs side by side: seen from the side, one over the other. Legs
  // apart along the floor (a step) leave background between them, from the knees down.
  int rows = 0, apart = 0;
  for (int y = static_cast<int>(pr.box.y + 0.70 * H); y < static_cast<int>(pr.box.y + 0.90 * H);
       ++y) {
    const uint8_t* m = pr.mask.ptr<uint8_t>(y);
    int last = -1, widestGap = 0;
    for (int x = pr.box.x; x < pr.box.br().x; ++x) {
      if (!m[x]) continue;
      if (last >= 0) widestGap = std::max(widestGap, x - last - 1);
      last = x;
    }
    ++rows;
    apart += widestGap >= o.strideGap * H ? 1 : 0;
  }
  if (rows > 0 && apart * 3 >= rows) {
    out->flags |= kFeatureStride;
    addReason(out,
              "The legs are apart front to back (a step?): the side view's parts assume the "
              "capture pose, legs side by side; stand still with the feet apart sideways.");
  }
  // Forward (the subject's +Z) in the image: from the camera, or from the role.
  double fwdX = out->role == ViewRole::kLeft ? -1.0 : 1.0;
  if (camera) {
    const Eigen::Vector3d c0(0, 0.1, 0), c1(0, 0.1, 0.2);
    const auto p0 = camera->project(c0), p1 = camera->project(c1);
    if (p0.inFront && p1.inFront) fwdX = p1.pixel.x() > p0.pixel.x() ? 1.0 : -1.0;
  }
  const Landmark toe = nearToe(out->role), heel = nearHeel(out->role);
  const int bandTop = static_cast<int>(std::floor(sole - o.footBand * H));
  // Toe: lowest-forward, heel: lowest-backward (the studio's "z - 3y" rule seen from the side).
  auto extreme = [&](double sx) {
    return argminOn(w, 0, w.n() - 1, [&](const cv::Point& q) {
      if (q.y < bandTop) return 1e18;
      return -(sx * q.x + 3.0 * q.y);
    });
  };
  const int iToe = extreme(fwdX), iHeel = extreme(-fwdX);
  const bool feetCut = sole >= pr.mask.rows - 1;
  const double conf = feetCut ? o.estimatedConfidence : 0.85;
  setPoint(out, toe, onBoundary(w.at(iToe), {fwdX, 1}), conf, !feetCut,
           w.orig[static_cast<size_t>(w.wrap(iToe))]);
  setPoint(out, heel, onBoundary(w.at(iHeel), {-fwdX, 1}), conf, !feetCut,
           w.orig[static_cast<size_t>(w.wrap(iHeel))]);
  out->limits = proportionalLimits(out->point(Landmark::kHeadTop).pixel.y, sole + 0.5, o);
}

// The far foot of a side view. Seen from the side and above, it stands higher in the image
// than the near one, so it shows where it reaches beyond the near foot's toe or heel (lifted
// off the sole line), above the near foot with background between them, and, continuing its
// sole line, where it meets the near foot's instep before the near shin covers it.
void labelFarFoot(const Prepared& pr, const FeatureOptions& o, ViewFeatures* out) {
  const bool left = out->role == ViewRole::kLeft;
  const uint8_t far = static_cast<uint8_t>(left ? BodyPart::kRightLeg : BodyPart::kLeftLeg);
  const double toeX = out->point(nearToe(out->role)).pixel.x;
  const double heelX = out->point(nearHeel(out->role)).pixel.x;
  const double lo = std::min(toeX, heelX) - o.farFootMargin * pr.height;
  const double hi = std::max(toeX, heelX) + o.farFootMargin * pr.height;
  const int sole = pr.box.br().y - 1;
  const int top =
      std::max(pr.box.y, static_cast<int>(std::floor(sole - o.farFootBand * pr.height)));
  const int lift = std::max(2, static_cast<int>(std::lround(o.farFootLift * pr.height)));
  auto on = [&](int y, int x) { return pr.mask.at<uint8_t>(y, x) != 0; };
  // Per column: -1 while unknown, the row of the far foot's sole where it was seen, or
  // kShin where a run goes on up out of the band (the near shin covers the far foot there).
  constexpr int kShin = -2;
  std::vector<int> farSole(static_cast<size_t>(pr.box.width), -1);
  for (int x = pr.box.x; x < pr.box.br().x; ++x) {
    const bool beyond = x < lo || x > hi;
    int y = sole;
    bool lowest = true;
    while (y >= top) {
      while (y >= top && !on(y, x)) --y;
      if (y < top) break;
      const int bottom = y;
      while (y >= top && on(y, x)) --y;
      if (y < top) {
        if (lowest) farSole[static_cast<size_t>(x - pr.box.x)] = kShin;
        break;
      }
      if (beyond ? bottom <= sole - lift : !lowest) {
        for (int r = y + 1; r <= bottom; ++r) out->labels.at<uint8_t>(r, x) = far;
        farSole[static_cast<size_t>(x - pr.box.x)] = bottom;
      }
      lowest = false;
    }
  }
  // The far sole line through the columns where it was seen, continued towards the shin.
  double sx = 0, sy = 0, sxx = 0, sxy = 0, k = 0;
  int nearest = -1;  // the seen column next to the shin
  const int shinX = static_cast<int>(std::lround(0.5 * (toeX + heelX)));
  for (int x = pr.box.x; x < pr.box.br().x; ++x) {
    const int v = farSole[static_cast<size_t>(x - pr.box.x)];
    if (v < 0) continue;
    sx += x, sy += v, sxx += double(x) * x, sxy += double(x) * v, k += 1;
    if (nearest < 0 || std::abs(x - shinX) < std::abs(nearest - shinX)) nearest = x;
  }
  if (k < 3 || sxx * k - sx * sx < 1e-9) return;
  const double slope = (sxy * k - sx * sy) / (sxx * k - sx * sx);
  const double base = (sy - slope * sx) / k;
  const int step = nearest < shinX ? 1 : -1;
  for (int x = nearest + step; x >= pr.box.x && x < pr.box.br().x; x += step) {
    if (farSole[static_cast<size_t>(x - pr.box.x)] == kShin) break;
    const int y1 = static_cast<int>(std::floor(base + slope * x));
    for (int y = std::max(top, pr.box.y); y <= std::min(y1, sole); ++y) {
      if (on(y, x)) out->labels.at<uint8_t>(y, x) = far;
    }
  }
}

// Side views by rows; the near leg from the thighs' top (the hip joints, above the crotch);
// the far foot where it shows.
// The thigh's top rises from the buttock (the pelvis's, as in back views) at the back to the
// hip's front, as in front views.
void labelSide(const Prepared& pr, const FeatureOptions& o, ViewFeatures* out) {
  out->labels.setTo(0);
  const bool left = out->role == ViewRole::kLeft;
  const BodyPart leg = left ? BodyPart::kLeftLeg : BodyPart::kRightLeg;
  PartLimits lim = out->limits;
  const double H = pr.height;
  const double crotchY = lim.crotchY;
  lim.crotchY = std::max(lim.armpitY, crotchY - std::max(o.legRise, o.legRiseBack) * H);
  labelByRows(pr.mask, lim, leg, pr.box, &out->labels);
  const double fwd = forwardOnImage(*out);
  const int row = std::clamp(static_cast<int>(crotchY), pr.box.y, pr.box.br().y - 1);
  int x0 = -1, x1 = -1;  // the body's extent at the crotch row
  for (int x = pr.box.x; x < pr.box.br().x; ++x) {
    if (!pr.mask.at<uint8_t>(row, x)) continue;
    if (x0 < 0) x0 = x;
    x1 = x;
  }
  if (x0 < 0 || x1 <= x0) return;
  const int yEnd = static_cast<int>(std::min(std::ceil(crotchY), double(pr.box.br().y)));
  for (int y = std::max(pr.box.y, static_cast<int>(lim.crotchY)); y < yEnd; ++y) {
    const uint8_t* m = pr.mask.ptr<uint8_t>(y);
    uint8_t* l = out->labels.ptr<uint8_t>(y);
    for (int x = pr.box.x; x < pr.box.br().x; ++x) {
      if (!m[x]) continue;
      const double f = std::clamp((x - x0) / double(x1 - x0), 0.0, 1.0);  // 0 at image left
      const double front = fwd > 0 ? f : 1.0 - f;
      const double rise = (o.legRiseBack + (o.legRise - o.legRiseBack) * front) * H;
      if (y < crotchY - rise) l[x] = static_cast<uint8_t>(BodyPart::kTorso);
    }
  }
  labelFarFoot(pr, o, out);
}

void finishStatus(ViewFeatures* out) {
  if (out->status == FeatureStatus::kNoPerson || out->status == FeatureStatus::kBadInput) return;
  bool all = true;
  for (Landmark l : out->reported) all = all && out->point(l).found;
  const uint32_t doubts = kFeatureNoArmpitGap | kFeatureNoCrotchGap | kFeatureCutByBorder |
                          kFeatureNoReference | kFeatureImplausibleShape | kFeatureObliqueView |
                          kFeatureStride | kFeatureInPieces;
  out->status = all && !(out->flags & doubts) ? FeatureStatus::kOk : FeatureStatus::kPartial;
  if (out->reason.empty()) out->reason = "ok";
}

// The subject's vertical axis in the world, from the body's column in two views: each column
// (ViewFeatures::bodyColumn, below the head's top) spans a plane through its camera; the axis
// is where they meet.
struct BodyAxis {
  Eigen::Vector3d point, dir;
};

Result<BodyAxis> bodyAxis(const ViewFeatures& a, const Camera& camA, const ViewFeatures& b,
                          const Camera& camB) {
  auto columnPlane = [](const Camera& cam, const ViewFeatures& f, Eigen::Vector3d* n,
                        double* d) -> bool {
    const double x = f.bodyColumn;
    const double y = 0.5 * (f.limits.headTopY + f.limits.soleY);
    const auto r0 = cam.ray({x, y});
    const auto r1 = cam.ray({x, y + 50});
    Eigen::Vector3d normal = r0.direction.cross(r1.direction);
    if (normal.norm() < 1e-12) return false;
    *n = normal.normalized();
    *d = n->dot(r0.origin);
    return true;
  };
  Eigen::Vector3d n0, n1;
  double d0 = 0, d1 = 0;
  if (!columnPlane(camA, a, &n0, &d0) || !columnPlane(camB, b, &n1, &d1)) {
    return failedPrecondition("the body's column gives a degenerate plane");
  }
  Eigen::Vector3d dir = n0.cross(n1);
  if (dir.norm() < 0.2) return failedPrecondition("the two views are nearly parallel");
  dir.normalize();
  if (dir.y() < 0) dir = -dir;
  Eigen::Matrix3d A;
  A.row(0) = n0.transpose();
  A.row(1) = n1.transpose();
  A.row(2) = dir.transpose();
  return BodyAxis{A.colPivHouseholderQr().solve(Eigen::Vector3d(d0, d1, 0)), dir};
}

// A pixel of `cam` lifted onto the plane that contains the axis and faces that camera.
std::optional<Eigen::Vector3d> liftToAxisPlane(const Camera& cam, const BodyAxis& axis,
                                               const cv::Point2d& px) {
  Eigen::Vector3d n = cam.viewDirection();
  n -= n.dot(axis.dir) * axis.dir;
  if (n.norm() < 1e-9) return std::nullopt;
  n.normalize();
  const auto ray = cam.ray({px.x, px.y});
  const double den = n.dot(ray.direction);
  if (std::abs(den) < 1e-9) return std::nullopt;
  const double s = n.dot(axis.point - ray.origin) / den;
  if (s <= 0) return std::nullopt;
  return Eigen::Vector3d(ray.origin + s * ray.direction);
}

std::optional<cv::Point2d> projectTo(const Camera& cam, const Eigen::Vector3d& x) {
  const auto p = cam.project(x);
  if (!p.inFront) return std::nullopt;
  return cv::Point2d(p.pixel.x(), p.pixel.y());
}

// `to`'s limits with the neck, armpit and crotch rows of `from`: each row at the body's
// column is lifted onto the axis plane and projected into `to`.
Result<PartLimits> limitsOnAxis(const BodyAxis& axis, const ViewFeatures& from,
                                const Camera& fromCamera, const ViewFeatures& to,
                                const Camera& toCamera) {
  const double x = from.bodyColumn;
  auto transfer = [&](double row, double* out) -> bool {
    const auto p = liftToAxisPlane(fromCamera, axis, {x, row});
    if (!p) return false;
    const auto q = projectTo(toCamera, *p);
    if (!q) return false;
    *out = q->y;
    return true;
  };
  PartLimits lim = to.limits;
  if (!transfer(from.limits.neckY, &lim.neckY) || !transfer(from.limits.armpitY, &lim.armpitY) ||
      !transfer(from.limits.crotchY, &lim.crotchY)) {
    return failedPrecondition("transferLimits: a limit does not project into the side view");
  }
  return lim;
}

// Pixels per metre of `cam` at world point x.
double pixelsPerMetre(const Camera& cam, const Eigen::Vector3d& x) {
  const double z = cam.toCamera(x).z();
  return z > 1e-6 ? cam.K(1, 1) / z : 0.0;
}

// The colour step between columns x - 1 and x of `image` (BGR), over rows y - 1 .. y + 1
// where both pixels are on the mask: `size` the absolute differences of B, G and R summed, -1
// when either pixel of row y is off the mask (the silhouette's own border is not a boundary
// between two parts); `drop` the differences summed with their signs, column x - 1 minus
// column x (> 0: column x is the darker).
struct ColourStep {
  int size = -1;
  int drop = 0;
};

ColourStep colourStep(const cv::Mat& image, const cv::Mat& mask, int y, int x) {
  ColourStep s;
  if (x < 1 || x >= image.cols || !mask.at<uint8_t>(y, x - 1) || !mask.at<uint8_t>(y, x)) {
    return s;
  }
  s.size = 0;
  for (int r = std::max(0, y - 1); r <= std::min(image.rows - 1, y + 1); ++r) {
    if (!mask.at<uint8_t>(r, x - 1) || !mask.at<uint8_t>(r, x)) continue;
    const cv::Vec3b* row = image.ptr<cv::Vec3b>(r);
    for (int c = 0; c < 3; ++c) {
      const int d = int{row[x - 1][c]} - int{row[x][c]};
      s.size += std::abs(d);
      s.drop += d;
    }
  }
  return s;
}

// The near arm's outline where it lies on the torso or thigh (which the silhouette cannot
// show), from the colour image: each of the arm's two edges moves, row by row, by an offset of
// at most o.armEdgeSearch pixels onto the strongest colour steps, as one smooth path over the
// rows (a dynamic programme: each pixel of offset from the shape the front view gives costs
// armEdgePrior, each pixel of change between rows armEdgeBend; a step below armEdgeMin counts
// nothing), so that the texture of clothes does not pull single rows away. A step across
// which the arm is not the darker side counts armEdgeBrighter of itself: where sleeve and
// shirt are one fabric the arm's shaded rim is the edge, and noise or the shirt's own shading
// ramps are as often brighter as darker towards the arm. Pixels the arm
// gives up get back their label from `before` (the labels under the arm); pixels it gains
// become the arm's unless they are the head's.
void refineArmEdges(const cv::Mat& image, const cv::Mat& mask, const cv::Mat& before,
                    const cv::Rect& box, BodyPart part, const FeatureOptions& o, cv::Mat* labels) {
  const int reach = o.armEdgeSearch;
  const int states = 2 * reach + 1;
  const auto arm = static_cast<uint8_t>(part);
  const int y0 = box.y;
  const int rows = box.height;
  if (rows <= 0) return;
  // The tube's run in each row: [lo, hi], -1 where the row has none.
  std::vector<int> lo(static_cast<size_t>(rows), -1), hi(static_cast<size_t>(rows), -1);
  for (int r = 0; r < rows; ++r) {
    const uint8_t* l = labels->ptr<uint8_t>(y0 + r);
    for (int x = box.x; x < box.br().x; ++x) {
      if (l[x] != arm) continue;
      if (lo[static_cast<size_t>(r)] < 0) lo[static_cast<size_t>(r)] = x;
      hi[static_cast<size_t>(r)] = x;
    }
  }
  // One edge: `boundary(r)` is the column c where the arm begins (left edge, armSide +1: the
  // arm is column c) or ends before (right edge, armSide -1: the arm is column c - 1) in row r,
  // or -1 where that edge is the silhouette's own border or absent. Returns the offset per row
  // (0 where the edge is not refined).
  auto solve = [&](auto boundary, int armSide) {
    std::vector<int> best(static_cast<size_t>(rows), 0);
    std::vector<double> value(static_cast<size_t>(states)), next(static_cast<size_t>(states));
    std::vector<int> from(static_cast<size_t>(rows * states), 0);
    int r = 0;
    while (r < rows) {
      if (boundary(r) < 0) {
        ++r;
        continue;
      }
      const int start = r;
      for (; r < rows && boundary(r) >= 0; ++r) {
        const int c = boundary(r);
        for (int k = 0; k < states; ++k) {
          const int off = k - reach;
          const ColourStep cs = colourStep(image, mask, y0 + r, c + off);
          const double step = armSide * cs.drop > 0 ? cs.size : o.armEdgeBrighter * cs.size;
          const double gain = (step >= o.armEdgeMin ? step : 0) - o.armEdgePrior * std::abs(off);
          double prev = 0;
          int arg = k;
          if (r > start) {
            prev = -1e300;
            for (int j = 0; j < states; ++j) {
              const double v = value[static_cast<size_t>(j)] - o.armEdgeBend * std::abs(j - k);
              if (v > prev) {
                prev = v;
                arg = j;
              }
            }
          }
          next[static_cast<size_t>(k)] = prev + gain;
          from[static_cast<size_t>(r * states + k)] = arg;
        }
        std::swap(value, next);
      }
      int k = static_cast<int>(std::max_element(value.begin(), value.end()) - value.begin());
      for (int q = r - 1; q >= start; --q) {
        best[static_cast<size_t>(q)] = k - reach;
        k = from[static_cast<size_t>(q * states + k)];
      }
    }
    return best;
  };
  auto inside = [&](int r, int x) {
    return x >= 0 && x < mask.cols && mask.at<uint8_t>(y0 + r, x) != 0;
  };
  const std::vector<int> left = solve(
      [&](int r) {
        const int x = lo[static_cast<size_t>(r)];
        return x >= 0 && inside(r, x - 1) ? x : -1;
      },
      +1);
  const std::vector<int> right = solve(
      [&](int r) {
        const int x = hi[static_cast<size_t>(r)];
        return x >= 0 && inside(r, x + 1) ? x + 1 : -1;
      },
      -1);
  for (int r = 0; r < rows; ++r) {
    const int a = lo[static_cast<size_t>(r)], z = hi[static_cast<size_t>(r)];
    if (a < 0) continue;
    const int newLo = a + left[static_cast<size_t>(r)];
    const int newHi = z + right[static_cast<size_t>(r)];
    if (newHi < newLo) continue;
    uint8_t* l = labels->ptr<uint8_t>(y0 + r);
    const uint8_t* m = mask.ptr<uint8_t>(y0 + r);
    const uint8_t* b = before.ptr<uint8_t>(r);  // column x at b[x - box.x]
    auto take = [&](int x) {
      // Never into the head: its outline against the neck and the chin are strong colour
      // steps near the arm's top (the tube from the front view may cover head-labelled
      // pixels there; letting the image extend it too costs 0.03 points on noisy sets).
      if (x >= box.x && x < box.br().x && m[x] &&
          b[x - box.x] != static_cast<uint8_t>(BodyPart::kHead)) {
        l[x] = arm;
      }
    };
    auto giveBack = [&](int x) { l[x] = b[x - box.x]; };
    // The run becomes [newLo, newHi]: what it left of [a, z] goes back, what it gained
    // outside [a, z] becomes the arm's (both edges may move past a narrow run).
    for (int x = a; x <= z; ++x) {
      if (x < newLo || x > newHi) giveBack(x);
    }
    for (int x = newLo; x <= newHi; ++x) {
      if (x < a || x > z) take(x);
    }
  }
}

// The side view's near arm: the front view's arm lifted onto the body's frontal plane and
// projected into the side view, as a tube from the shoulder's top to the hand tip whose radius
// follows the arm's thickness profile (seen from the front; the arm is about as deep as wide).
// Its top is the deltoid's dome; the relaxed arm hangs with the hand a little forward of the
// shoulder; the hand shows its breadth and narrows to the finger tips.
// With the colour image, its two edges are then moved onto the outline the image shows
// (refineArmEdges).
void labelNearArm(const ViewFeatures& from, const Camera& fromCam, const BodyAxis& axis,
                  const Camera& toCam, const cv::Mat& mask, const cv::Mat& image,
                  const FeatureOptions& o, ViewFeatures* to) {
  const bool left = to->role == ViewRole::kLeft;
  const ArmAxis& arm = from.arms[left ? 0 : 1];
  if (!arm.valid) return;
  const auto top3 = liftToAxisPlane(fromCam, axis, arm.top);
  const auto r3 = liftToAxisPlane(fromCam, axis, arm.root);
  const auto t3 = liftToAxisPlane(fromCam, axis, arm.tip);
  if (!top3 || !r3 || !t3) return;
  const Eigen::Vector3d mid = 0.5 * (*r3 + *t3);
  const double fromPpm = pixelsPerMetre(fromCam, mid);
  const auto top = projectTo(toCam, *top3);
  const auto root = projectTo(toCam, *r3);
  auto tip = projectTo(toCam, *t3);
  if (!top || !root || !tip || fromPpm <= 0) return;
  const double stature = to->limits.soleY - to->limits.headTopY;
  tip->x += forwardOnImage(*to) * o.handForward * stature;
  const double scale = o.armDepthRatio * pixelsPerMetre(toCam, mid) / fromPpm;
  const double palm = 0.5 * o.handBreadth * stature;
  double rmax = palm;
  for (double r : arm.halfWidthPx) rmax = std::max(rmax, r * scale);
  const BodyPart part = left ? BodyPart::kLeftArm : BodyPart::kRightArm;
  // Parameter along the tube: 0 at the top, sr at the root, 1 at the tip.
  const cv::Point2d d = *tip - *top;
  const double len2 = std::max(dot(d, d), 1e-9);
  const double sr = std::clamp(dot(*root - *top, d) / len2, 0.0, 0.99);
  // The hand is flat with the palm towards the body: the front sees its thickness, the side
  // its breadth. Hand length and breadth from the stature.
  const double frontHeight = from.limits.soleY - from.limits.headTopY;
  const double armLen = std::hypot(arm.tip.x - arm.root.x, arm.tip.y - arm.root.y);
  const double handFrom =
      armLen > 0 ? std::max(sr, 1.0 - o.handLength * frontHeight / armLen * (1.0 - sr)) : 1.0;
  auto radiusAt = [&](double s) {
    if (s <= sr) return arm.halfWidthPx[0] * scale;
    const double u = (s - sr) / (1.0 - sr) * (kArmProfile - 1);
    const int k = std::min(kArmProfile - 2, static_cast<int>(u));
    const double f = u - k;
    const double r = scale * ((1 - f) * arm.halfWidthPx[static_cast<size_t>(k)] +
                              f * arm.halfWidthPx[static_cast<size_t>(k + 1)]);
    if (s < handFrom) return r;
    // The palm's breadth over the hand's first half, then an elliptic taper to the tips.
    const double h = (s - handFrom) / std::max(1e-9, 1.0 - handFrom);
    if (h < 0.5) return std::max(r, palm);
    const double v = 2.0 * h - 1.0;
    return palm * std::sqrt(std::max(0.0, 1.0 - v * v));
  };
  const double cap = o.armCapRatio * radiusAt(0);
  const double reach = std::max(rmax, cap);
  const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::min(top->x, tip->x) - reach - 1),
                                          static_cast<int>(std::min(top->y, tip->y) - reach - 1)),
                                cv::Point(static_cast<int>(std::max(top->x, tip->x) + reach + 2),
                                          static_cast<int>(std::max(top->y, tip->y) + reach + 2))) &
                       cv::Rect(0, 0, mask.cols, mask.rows);
  const bool refine = !image.empty() && o.armEdgeSearch > 0;
  const cv::Mat before = refine ? to->labels(box).clone() : cv::Mat();
  for (int y = box.y; y < box.br().y; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    uint8_t* l = to->labels.ptr<uint8_t>(y);
    for (int x = box.x; x < box.br().x; ++x) {
      if (!m[x]) continue;
      const cv::Point2d q(x - top->x, y - top->y);
      const double s = dot(q, d) / len2;
      if (s > 1) continue;
      if (s < 0) {  // above the top: the dome
        if (dot(q, q) <= cap * cap) l[x] = static_cast<uint8_t>(part);
        continue;
      }
      const cv::Point2d e = q - s * d;
      const double r = radiusAt(s);
      if (dot(e, e) <= r * r) l[x] = static_cast<uint8_t>(part);
    }
  }
  if (refine) refineArmEdges(image, mask, before, box, part, o, &to->labels);
}

}  // namespace

void FeatureDetector::detectView(const ViewSilhouette& view, ViewFeatures* out) const {
  std::vector<ViewFeatures> one;
  detect({view}, &one);
  *out = std::move(one.front());
}

namespace {

// A front/back view whose armpits and crotch were seen: the best reference for side views.
bool seesKeyPoints(const ViewFeatures& f) {
  return f.point(Landmark::kCrotch).found && f.point(Landmark::kLeftArmpit).found &&
         f.point(Landmark::kRightArmpit).found;
}

}  // namespace

void FeatureDetector::detect(const std::vector<ViewSilhouette>& views,
                             std::vector<ViewFeatures>* out) const {
  out->assign(views.size(), ViewFeatures{});
  std::vector<Prepared> prepared(views.size());
  // Front and back first: they are the reference for the side views (the best: a front view
  // with its armpits and crotch seen, then a back view).
  int reference = -1;
  auto rank = [&](int k) {
    if (k < 0) return -1;
    const ViewFeatures& g = (*out)[static_cast<size_t>(k)];
    return (seesKeyPoints(g) ? 2 : 0) + (g.role == ViewRole::kFront ? 1 : 0);
  };
  for (size_t i = 0; i < views.size(); ++i) {
    if (isSideRole(views[i].role)) continue;
    ViewFeatures& f = (*out)[i];
    if (!prepare(views[i], &f, &prepared[i])) continue;
    f.status = FeatureStatus::kPartial;
    detectFrontBack(options_, prepared[i], &f);
    finishLabels(prepared[i].chain, prepared[i].box, &f);
    finishStatus(&f);
    if (views[i].camera && rank(static_cast<int>(i)) > rank(reference)) {
      reference = static_cast<int>(i);
    }
  }
  for (size_t i = 0; i < views.size(); ++i) {
    if (!isSideRole(views[i].role)) continue;
    ViewFeatures& f = (*out)[i];
    if (!prepare(views[i], &f, &prepared[i])) continue;
    f.status = FeatureStatus::kPartial;
    detectSide(options_, prepared[i], views[i].camera, &f);
    // The limits and the near arm from the reference view, through the body's axis.
    std::optional<BodyAxis> axis;
    if (reference >= 0 && views[i].camera) {
      const ViewFeatures& ref = (*out)[static_cast<size_t>(reference)];
      const Camera& refCam = *views[static_cast<size_t>(reference)].camera;
      if (auto a = bodyAxis(ref, refCam, f, *views[i].camera); a.isOk()) {
        if (auto lim = limitsOnAxis(*a, ref, refCam, f, *views[i].camera); lim.isOk()) {
          f.limits = *lim;
          axis = *a;
        }
      }
    }
    if (!axis) {
      f.flags |= kFeatureNoReference;
      addReason(&f,
                "Side view without a usable front or back view (with calibration): the part "
                "limits are estimated from body proportions (give the front view and the "
                "calibrations to align them).");
    }
    labelSide(prepared[i], options_, &f);
    if (axis) {
      labelNearArm((*out)[static_cast<size_t>(reference)],
                   *views[static_cast<size_t>(reference)].camera, *axis, *views[i].camera,
                   prepared[i].mask, prepared[i].image, options_, &f);
    }
    finishLabels(prepared[i].chain, prepared[i].box, &f);
    finishStatus(&f);
  }
}

Result<PartLimits> transferLimits(const ViewFeatures& from, const Camera& fromCamera,
                                  const ViewFeatures& to, const Camera& toCamera) {
  auto axis = bodyAxis(from, fromCamera, to, toCamera);
  if (!axis.isOk()) return failedPrecondition(str("transferLimits: ", axis.status().message()));
  return limitsOnAxis(*axis, from, fromCamera, to, toCamera);
}

cv::Vec3b partColour(BodyPart part) {
  static const cv::Vec3b palette[kBodyPartCount] = {
      {0, 0, 0},     {60, 200, 255}, {200, 120, 40}, {60, 60, 220},
      {60, 200, 60}, {200, 60, 200}, {40, 160, 160}, {200, 200, 60},
  };
  return palette[static_cast<int>(part) % kBodyPartCount];
}

void drawFeatures(const ViewFeatures& f, const std::vector<cv::Point>& chain, cv::Mat* bgr) {
  MC_CHECK(bgr && bgr->type() == CV_8UC3, "drawFeatures: needs a BGR image");
  // Parts, blended.
  if (!f.labels.empty() && f.labels.size() == bgr->size()) {
    for (int y = 0; y < bgr->rows; ++y) {
      const uint8_t* l = f.labels.ptr<uint8_t>(y);
      cv::Vec3b* p = bgr->ptr<cv::Vec3b>(y);
      for (int x = 0; x < bgr->cols; ++x) {
        if (!l[x]) continue;
        const cv::Vec3b c = partColour(static_cast<BodyPart>(l[x]));
        for (int k = 0; k < 3; ++k) p[x][k] = static_cast<uint8_t>((p[x][k] + c[k]) / 2);
      }
    }
  }
  // Limits.
  const double rows[] = {f.limits.headTopY, f.limits.neckY, f.limits.armpitY, f.limits.crotchY,
                         f.limits.soleY};
  if (f.status == FeatureStatus::kOk || f.status == FeatureStatus::kPartial) {
    for (double r : rows) {
      const int y = static_cast<int>(std::lround(r));
      cv::line(*bgr, {0, y}, {bgr->cols - 1, y}, cv::Scalar(160, 160, 160), 1, cv::LINE_4);
    }
  }
  // The border chain in part colours.
  for (const ChainSpan& s : f.spans) {
    const cv::Vec3b c = partColour(s.part);
    for (int i = s.begin; i < s.end && i < static_cast<int>(chain.size()); ++i) {
      const cv::Point& p = chain[static_cast<size_t>(i)];
      if (p.x >= 0 && p.y >= 0 && p.x < bgr->cols && p.y < bgr->rows) {
        bgr->at<cv::Vec3b>(p) = s.part == BodyPart::kNone ? cv::Vec3b(255, 255, 255) : c;
      }
    }
  }
  for (Landmark l : f.reported) {
    const FeaturePoint& p = f.point(l);
    if (p.confidence <= 0) continue;
    const cv::Point c(static_cast<int>(std::lround(p.pixel.x)),
                      static_cast<int>(std::lround(p.pixel.y)));
    const cv::Scalar colour = p.found ? cv::Scalar(255, 0, 255) : cv::Scalar(0, 165, 255);
    cv::circle(*bgr, c, 3, colour, p.found ? cv::FILLED : 1, cv::LINE_AA);
    // Names of points left of the head go to their left, so pairs (armpits) do not overlap.
    const double mid = f.point(Landmark::kHeadTop).pixel.x;
    int base = 0;
    const cv::Size ts = cv::getTextSize(toString(l), cv::FONT_HERSHEY_PLAIN, 0.8, 1, &base);
    const cv::Point at = l != Landmark::kHeadTop && p.pixel.x < mid
                             ? c + cv::Point(-5 - ts.width, -4)
                             : c + cv::Point(5, -4);
    cv::putText(*bgr, toString(l), at, cv::FONT_HERSHEY_PLAIN, 0.8, colour, 1, cv::LINE_AA);
  }
  cv::putText(*bgr, str(f.view, " (", toString(f.role), "): ", toString(f.status)), {6, 16},
              cv::FONT_HERSHEY_PLAIN, 1.0, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

}  // namespace modelcap
