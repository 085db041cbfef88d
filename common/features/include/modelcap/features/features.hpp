// Body features from silhouettes (paper section 2.3): the extremities (head top, hand tips,
// feet), the key points (armpits, crotch), the horizontal limits between the parts and the
// partition of the silhouette into the seven major body parts (head, shoulders, torso, both
// arms, both legs), as a label image and as spans of the border chain.
//
// Method, front and back views (the capture pose: arms away from the body, feet apart):
// the border chain is walked head -> one hand -> its foot -> the other foot -> the other
// hand. Head top = top of the chain in the central band; feet = lowest points of the two
// blobs of the bottom band (toe tips in the front view, heels in the back view); hands = the
// lateral extremes, refined to the farthest point along the arm's axis; armpit = the point
// of the hand-to-foot span deepest into the arm/torso gap along the gap's bisector; crotch =
// the apex of the foot-to-foot span. A gap that is missing (arm on the torso, legs together)
// or ends in a flat hem (skirt, coat) is reported, and that point is estimated from body
// proportions with a low confidence. Neck = the narrowest row between head and shoulders.
// Parts: head above the neck, each arm cut off at the line through its armpit across the arm,
// legs below the crotch split at its column, shoulders above the armpit row, torso the rest.
// Side views: head top, the near foot's toe and heel; the limits come from the front (or
// back) view through the calibration (the rows where the same body heights project), or
// from proportions when there is no such view (flagged).
//
// "Left"/"right" are always the subject's own sides (the subject faces world +Z, its left
// is +X): in the front view its left hand is on the image's right.
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

// Which side of the subject a camera sees.
enum class ViewRole { kFront, kBack, kLeft, kRight };
const char* toString(ViewRole role);
// "front", "back", "left", "right"; anything else is an error naming the choices.
Result<ViewRole> parseViewRole(std::string_view text);
// The role from the calibration: the camera's optical axis against the subject's axes
// (facing +Z, left +X): the role whose direction is nearest. `angleDeg` (optional) gets the
// angle to it; more than 30 degrees means the rig is not orthogonal around the subject.
ViewRole viewRoleOf(const Camera& camera, double* angleDeg = nullptr);
// True when the subject's left side is on the image's right (front view).
bool subjectLeftOnImageRight(ViewRole role);
// Left and right views: they see the subject from the side.
inline bool isSideRole(ViewRole role) {
  return role == ViewRole::kLeft || role == ViewRole::kRight;
}

// The seven major body parts; values of the label image (BodyFeatures.Part).
enum class BodyPart : uint8_t {
  kNone = 0,
  kHead = 1,
  kShoulders = 2,
  kTorso = 3,
  kLeftArm = 4,
  kRightArm = 5,
  kLeftLeg = 6,
  kRightLeg = 7,
};
inline constexpr int kBodyPartCount = 8;  // including kNone
const char* toString(BodyPart part);      // "head", "shoulders", ..., "l_arm", ...

// The landmarks, named as in the studio's ground truth.
enum class Landmark {
  kHeadTop,
  kLeftHandTip,
  kRightHandTip,
  kLeftFoot,  // toe tip
  kRightFoot,
  kLeftHeel,
  kRightHeel,
  kLeftArmpit,
  kRightArmpit,
  kCrotch,
};
inline constexpr int kLandmarkCount = 10;
const char* toString(Landmark landmark);  // "head_top", "l_hand_tip", ...
std::optional<Landmark> parseLandmark(std::string_view name);
// The landmarks a view of this role reports (front: head, hands, toes, armpits, crotch;
// back: heels instead of toes; left/right: head and the near foot's toe and heel).
std::vector<Landmark> landmarksOf(ViewRole role);

struct FeaturePoint {
  cv::Point2d pixel{0, 0};
  double confidence = 0;  // 0..1; < 0.5: estimated from proportions
  bool found = false;     // seen in the silhouette (not estimated)
  int chainIndex = -1;    // index into the view's chain, -1: none
};

enum class FeatureStatus {
  kOk,        // every feature of the view was found
  kPartial,   // some were estimated or missing; `reason` says which and why
  kNoPerson,  // the silhouette has no person
  kBadInput,  // mask or chain unusable
};
const char* toString(FeatureStatus status);

enum FeatureFlag : uint32_t {
  kFeatureNoArmpitGap = 1u << 0,
  kFeatureNoCrotchGap = 1u << 1,
  kFeatureCutByBorder = 1u << 2,
  kFeatureSeveralBlobs = 1u << 3,
  kFeatureNoReference = 1u << 4,
  kFeatureImplausibleShape = 1u << 5,
  kFeatureObliqueView = 1u << 6,  // the camera is > kMaxRoleAngleDeg from its role
  kFeatureKeyColouredClothes =
      1u << 7,                 // clothes near the key's colour (bands filled, keyed tighter)
  kFeatureStride = 1u << 8,    // side view: the feet apart front to back (a step)
  kFeatureInPieces = 1u << 9,  // the segmenter kept only the largest piece of the person
};
inline constexpr double kMaxRoleAngleDeg = 30.0;

// Rows of the horizontal limits between the parts (paper eq. 3), pixels.
struct PartLimits {
  double headTopY = 0, neckY = 0, armpitY = 0, crotchY = 0, soleY = 0;
};

// A run [begin, end) of chain indices of one part.
struct ChainSpan {
  BodyPart part = BodyPart::kNone;
  int begin = 0, end = 0;
};

// An arm seen in a front or back view: the top of the shoulder where the arm's cut ends, the
// middle of that cut (where the arm leaves the shoulders), the hand tip, and the arm's half
// thickness at kArmProfile points evenly from the root (the cut) to the tip. Side views use
// it to find the near arm, which lies on the torso there.
inline constexpr int kArmProfile = 6;
struct ArmAxis {
  bool valid = false;
  cv::Point2d top{0, 0}, root{0, 0}, tip{0, 0};
  std::array<double, kArmProfile> halfWidthPx{};
};

struct ViewFeatures {
  std::string view;
  ViewRole role = ViewRole::kFront;
  FeatureStatus status = FeatureStatus::kBadInput;
  uint32_t flags = 0;
  std::string reason;  // "ok" or one sentence per problem, each saying what to do
  std::array<FeaturePoint, kLandmarkCount> points{};  // indexed by Landmark
  std::vector<Landmark> reported;                     // landmarksOf(role)
  PartLimits limits;
  cv::Mat labels;                // CV_8U BodyPart per pixel, image size
  std::vector<ChainSpan> spans;  // covering the chain in order
  std::array<int, kBodyPartCount> partArea{};
  std::array<ArmAxis, 2> arms{};  // the subject's left [0] and right [1] arm (front/back views)
  // The body's column in the image (px): the mean centre of the head's rows within
  // FeatureOptions::headCapDepth of its top. The side views' body axis passes through it.
  double bodyColumn = 0;

  const FeaturePoint& point(Landmark l) const { return points[static_cast<size_t>(l)]; }
  FeaturePoint& point(Landmark l) { return points[static_cast<size_t>(l)]; }
};

// One view's silhouette as the segmenter gives it.
struct ViewSilhouette {
  std::string view;
  ViewRole role = ViewRole::kFront;
  const Camera* camera = nullptr;  // optional; needed to align side views with the front
  cv::Mat mask;                    // CV_8U, 0 / 255
  std::vector<cv::Point> chain;    // outer border, closed and 8-connected; empty: traced here
  bool hasPerson = true;           // false: the segmenter found no one (reason below)
  std::string segmenterReason;
  bool touchesBorder = false;  // segmenter flags (also checked here)
  bool severalBlobs = false;
  // Clothes close to the key's colour: bands of it were filled, or a tighter tolerance used.
  bool keyColouredClothes = false;
  bool cameApart = false;  // the person fell into pieces; the mask is the largest one
  // Optional: the colour image (CV_8UC3 BGR, the mask's size). Side views use it to find the
  // near arm's outline where it lies on the torso; without it the arm is the shape the front
  // view gives.
  cv::Mat image;
};

struct FeatureOptions {
  // Bands, as fractions of the silhouette's height H.
  double footBand = 0.05;        // bottom band in which the feet are the two blobs
  double liftedFootBand = 0.25;  // ... or in this one when a foot is off the ground
  // Side views: legs this far apart (fraction of H) below the knees are a stride, not the
  // capture pose.
  double strideGap = 0.03;
  double headBand = 0.20;  // head top searched within +-headBand*H of the body's column
  // The body's column is the mean centre of the head's rows this deep below its top (less
  // than two rows: the head top's own column, which noise and blur move by pixels on a round
  // skull).
  double headCapDepth = 0.04;
  double minArmGap = 0.05;     // an armpit gap at least this deep (hand tip below the apex)
  // Arms level or raised: the armpit is sought under the hand-to-foot chord above this
  // fraction of the height from the head top (armpits are at 0.2-0.3; the waist's own
  // hollow, lower, is not one).
  double armpitSearchFraction = 0.4;
  // ... and only for a hand at least this low (fraction of the height from the head top): a
  // hand above the shoulders leaves the armpit estimated.
  double armpitChordHandFraction = 0.15;
  double minCrotchGap = 0.06;  // a leg gap at least this deep (feet below the apex)
  // Hem test: the gap width just below the apex over its width lower down; a crotch narrows
  // to a point (small ratio), a skirt or coat hem is flat (ratio near 1).
  double hemRatio = 0.6;
  // A leg gap whose apex is lower than this (fraction of H above the soles) ends in a hem:
  // a crotch is at 0.43..0.5 of the stature.
  double minCrotchHeight = 0.38;
  // Front and back views: the thighs reach above the crotch on the outside, up to the hip
  // joints. The legs' top follows a fixed profile (features.cpp, kFrontLegTop / kBackLegTop:
  // the rise above the crotch against the column's distance from the crotch over the body's
  // half-width there), scaled per person by legTopScale + legTopGain * (c / h - 1), c the
  // body's width just above the crotch and h its width legTopHipRow*H higher: hips widest
  // above the crotch (a broad pelvis) keep the thighs low, thighs that bulge out at the
  // crotch reach higher. The scale is kept within [legTopScaleMin, legTopScaleMax].
  double legTopScale = 0.85;
  double legTopGain = 5.0;
  double legTopScaleBack = 1.05;  // the same in back views (the buttocks are the pelvis's)
  double legTopGainBack = 3.0;
  double legTopHipRow = 0.06;
  double legTopScaleMin = 0.5;
  double legTopScaleMax = 1.5;
  // Side views: the thighs' top, this far above the crotch seen from the front and back.
  double legRise = 0.065;
  double legRiseBack = 0.035;
  // Under a garment that hides the crotch (skirt, coat) the legs begin at the hips' estimated
  // level, this fraction of the height below the head top.
  double hiddenLegTop = 0.50;
  // Side views: the arm's depth (front to back) over its width seen from the front (1: as
  // deep as wide, which fits best; the hand is handled apart, below).
  double armDepthRatio = 1.0;
  // Side views: the hand's length and breadth as fractions of the stature (a flat hand, palm
  // towards the body, shows its breadth to the side cameras; with the wrist, and a little
  // more than the anthropometric 0.108 and 0.05, which fits the studio's subjects best).
  double handLength = 0.13;
  double handBreadth = 0.065;
  // Side views: the deltoid's dome above the arm's top, its radius over the arm's there; and
  // how far forward of the shoulder the relaxed arm's hand hangs (fraction of the stature).
  double armCapRatio = 0.7;
  double handForward = 0.01;
  // Side views with the colour image: the near arm's edges on the torso move to the strongest
  // colour step within this many pixels (0: off) when it is at least armEdgeMin (the sum of
  // the steps of B, G and R over three rows, 0..2295).
  int armEdgeSearch = 3;
  int armEdgeMin = 30;
  double armEdgePrior = 10;
  double armEdgeBend = 40;
  // A step across which the arm is not darker than what lies beside it counts this fraction
  // of itself: the arm's rim is usually the darker side, as its surface turns away from the
  // light there (1: colour steps alike whichever side is darker).
  double armEdgeBrighter = 0.5;
  // Side views: the far foot is looked for this high above the sole; beyond the near foot's
  // toe and heel (plus the margin) a column's lowest run is the far foot's when lifted this
  // far off the sole (fractions of the height). The band starts at the silhouette's lowest
  // row, which contact shadows can move down by pixels: at 0.10 the top of a far foot seen
  // from above then stuck out of it and went to the near leg.
  double farFootBand = 0.12;
  double farFootMargin = 0.01;
  double farFootLift = 0.012;
  // Proportions used when a point is not seen (fractions of the height from the head top).
  double armpitFraction = 0.245;
  double crotchFraction = 0.53;
  double neckFraction = 0.13;
  double estimatedConfidence = 0.3;

  Status validate() const;
};

class FeatureDetector {
 public:
  explicit FeatureDetector(const FeatureOptions& options = {});

  const FeatureOptions& options() const { return options_; }

  // One view on its own. Side views get their limits from proportions (kFeatureNoReference).
  void detectView(const ViewSilhouette& view, ViewFeatures* out) const;

  // A frame set: the front and back views first, then the side views with limits
  // transferred from them through the cameras (when every view has one). `out` gets one
  // ViewFeatures per input, same order.
  void detect(const std::vector<ViewSilhouette>& views, std::vector<ViewFeatures>* out) const;

 private:
  FeatureOptions options_;
};

// Limits of a side view from a front/back view: the body heights of the front view's rows
// (on the plane through the subject's axis facing that camera) projected into the side view.
// Fails when a camera is missing or the geometry is degenerate.
Result<PartLimits> transferLimits(const ViewFeatures& from, const Camera& fromCamera,
                                  const ViewFeatures& to, const Camera& toCamera);

// Principal axis (unit) of the pixels of `part` in a BodyPart label image within `roi`,
// oriented along `hint`, and their centroid; `hint` (unit) when there are fewer than 10.
cv::Point2d partAxis(const cv::Mat& labels, BodyPart part, cv::Point2d hint, const cv::Rect& roi,
                     cv::Point2d* centroid);

// The fixed label palette for overlays (BGR; kNone = black).
cv::Vec3b partColour(BodyPart part);
// Draws the chain coloured by part, the landmarks (found: filled, estimated: hollow, with
// names) and the limits as thin lines onto `bgr` (CV_8UC3, the view's image size).
void drawFeatures(const ViewFeatures& features, const std::vector<cv::Point>& chain, cv::Mat* bgr);

}  // namespace modelcap
