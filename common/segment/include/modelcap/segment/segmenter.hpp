// Person silhouettes from a blue (or any saturated) screen by chroma keying, or from a clean
// plate by background difference (paper sections 2.2-2.3), with the 8-connected border chain.
//
// Chroma key: every pixel's chromaticity c = (B+e, G+e, R+e) / (B+G+R+3e) (e = darkBias grey
// levels, which pulls the unreliable chroma of very dark pixels towards grey) is compared with
// the key's chromaticity k. The distance |c - k| divided by |grey - k| is 0 on the key at any
// brightness (shading, uneven lighting, contact shadows) and 1 on neutral grey: thresholds on
// it do not depend on luminance. Mixed rim pixels (spill, blur) fall in between.
// Hysteresis: pixels above strongThreshold seed the foreground; pixels above weakThreshold
// belong to it when 8-connected to a seed. The person is the largest seeded blob; small noise
// blobs are dropped; a morphological opening removes specks, and the pixels within 1 px of
// the rim are re-decided by a local two-colour (subject / backdrop) mixing model.
// Holes: background regions that reach the outside of the person (between an arm and the
// body, between the legs) are never filled. Enclosed holes (a hand on the hip) stay
// background when they are large and show the key; small ones, or ones whose pixels mostly do
// not look like the key, are filled.
// Cost: one pass over the image with a 256 KiB lookup table (6 bits per channel), contours of
// the candidate mask, then work in the person's bounding box only.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap {

enum class SegmentMethod {
  kChromaKey,        // blue / green screen
  kPlateDifference,  // difference to a clean plate (studios without a screen)
};

enum class KeyMode {
  kAuto,   // estimated on every frame from the image border (robust chroma mode)
  kGiven,  // SegmenterOptions::keyColour
  kPlate,  // estimated once from the clean plate (setCleanPlate)
};

struct SegmenterOptions {
  SegmentMethod method = SegmentMethod::kChromaKey;
  KeyMode keyMode = KeyMode::kAuto;
  cv::Vec3b keyColour{190, 80, 30};  // BGR; kGiven, and the fallback before any estimate
  int keyBorderPx = 4;               // kAuto: width of the image border strip sampled, pixels
  // kAuto: the lookup table is rebuilt when the estimated key chromaticity moves by more
  // than this (chromaticity units, 0..1).
  double keyRetuneTolerance = 0.01;
  // A key whose chromaticity is closer than this to grey is refused ("no key colour").
  double minKeySaturation = 0.08;
  double darkBias = 4.0;  // grey levels added to each channel before taking chromaticity

  // Normalised chroma distance from the key (0 = key, 1 = neutral grey): hysteresis.
  double strongThreshold = 0.5;    // seeds: certainly the subject
  double weakThreshold = 0.22;     // grown from the seeds
  double keyLikeThreshold = 0.12;  // below: "looks like the key" (hole test, soft alpha 0)
  // kAuto key, a person in pieces (kFlagCameApart, kFlagJoinedPieces, or kFlagSeveralBlobs
  // from blobs that do not stand beside it): clothes close to the key's colour. On a screen clean enough, a second try with the weak threshold at
  // weakNoiseFactor x the 99th percentile of the border strip's chroma distance (within
  // [minWeakThreshold, weakThreshold]) is kept when the person comes out in fewer pieces,
  // with kFlagKeyLikeClothes, no new doubt, and nothing that stood beside the person taken
  // in. Not used otherwise: shadows on the floor pass it too.
  // 0 = never.
  double weakNoiseFactor = 1.5;
  double minWeakThreshold = 0.14;
  // kAuto key, a person still in pieces after that: clothes of the key's own hue, darker than
  // the screen (navy on a blue screen), which chroma alone takes for the screen. A try with
  // this many grey levels added before chromaticity (instead of darkBias: it greys dark
  // pixels, so they are told from the screen by brightness) is kept on the same terms, with
  // kFlagKeyLikeClothes. Not used otherwise: contact shadows pass it too (see floorFraction).
  // 0 = never.
  double darkRetryBias = 60;
  // The floor zone: the bottom floorFraction of the person's box (at least 8 rows), its feet
  // and the contact shadows around them, which are dark pixels of the key's hue. The dark try
  // keeps the standard classes there (the harsh preset's 60 % shadows had joined the feet to
  // the image border), and the notch filling below leaves it alone. 0 = no floor zone.
  double floorFraction = 0.08;
  // Notches in the rim left by clothes of the key's hue, darker than the screen (a navy
  // stripe meeting the backdrop): what a closing with a square of half-side
  // notchRadiusFraction x the person's height adds is taken into the person where the pixel
  // is darker than notchDarkness x the backdrop around it. Raises kFlagKeyLikeClothes when
  // it fills 0.5 % of the person or more. 0 = off.
  double notchRadiusFraction = 0.012;
  double notchDarkness = 0.8;
  // kAuto key: when the border strip's 99th-percentile chroma distance (what is not
  // certainly the subject) exceeds this, a noisy screen, the classes come from a 3x3 mean
  // of the image; the rim refinement still works on the image itself. The studio preset
  // measures 0.04-0.11, the harsh one 0.18-0.26. 0 = never.
  double smoothAboveNoise = 0.14;
  // kAuto key: above this strip noise the image is very noisy (sensor noise of about 17 grey
  // levels or more on the studio's screen; the harsh preset measures up to 0.26): smoothed as
  // above, and kFlagNoisy raised. 0 = never.
  double noisyAboveNoise = 0.4;
  // kAuto key: when no key colour stands out on the image (noise spreads the screen's
  // chromaticities), it is sought on a mean of this many pixels square (and kFlagNoisy
  // raised). 0 or 1 = no second look.
  int noisyKeyMeanPx = 7;

  // kPlateDifference: score = max(chroma distance * plateChromaGain,
  //   luminance change outside [1 - plateShadowTolerance, 1 + plateHighlightTolerance]
  //   * plateLumaGain); the same thresholds apply to that score.
  double plateChromaGain = 6.0;
  double plateLumaGain = 2.0;
  double plateShadowTolerance = 0.45;    // darkening by a shadow still counts as background
  double plateHighlightTolerance = 0.2;  // brightening still counted as background

  // Rim refinement: pixels within 1 px of the rim are re-decided by their mixing fraction a
  // between the local subject colour and the local backdrop (see segmenter.cpp); subject
  // when a >= edgeAlphaThreshold. Skipped where the two differ by less than edgeMinContrast
  // (grey levels, Euclidean BGR).
  int refinePasses = 4;  // each pass can move the rim by 1 px; 0 = off
  double edgeAlphaThreshold = 0.33;
  double edgeMinContrast = 30.0;

  // Opening (removes specks and 1 px spurs) with a (2r+1)^2 ellipse; 0 = none.
  int morphRadiusPx = 1;
  // Also a closing with the same element. Off by default: it would also close real gaps
  // of up to 2r px (legs seen from the side); rim notches are left to the rim refinement
  // and pinholes to the hole filling.
  bool morphClose = false;
  int minBlobAreaPx = 150;    // blobs smaller than this are noise
  int minPersonAreaPx = 400;  // no blob this large: status kNoPerson
  // Another seeded blob larger than this fraction of the person raises kFlagSeveralBlobs.
  double secondBlobFraction = 0.15;
  // Such blobs one above the other, at most this fraction of their joint height apart (a belt
  // or stripes in the key's colour cut the person across), are pieces of the person: joined,
  // the bands between them bridged down the columns, and kFlagJoinedPieces raised. 0: never.
  double joinGapFraction = 0.06;
  int maxFilledHoleAreaPx = 200;  // enclosed holes smaller than this are filled
  // Enclosed holes where fewer than this fraction of the pixels look like the key are filled
  // (the subject's own colour, wrongly keyed), whatever their size.
  double holeKeyFraction = 0.5;
  double minAreaFraction = 0.003;  // of the image; outside [min, max]: kFlagImplausibleArea
  double maxAreaFraction = 0.7;

  bool despill = false;       // also produce a despilled colour image (for texturing)
  int despillRadiusPx = 4;    // band inside the silhouette rim that is despilled, pixels
  bool computeAlpha = false;  // also produce the soft alpha (person's box only)

  // Checks ranges and consistency; the message names the offending field.
  Status validate() const;
};

enum class SegmentStatus {
  kOk,        // a person was found (see flags for doubts)
  kNoPerson,  // nothing large enough in front of the key
  kBadInput,  // empty / wrong type image
  kBadKey,    // no usable key colour or clean plate
};
const char* toString(SegmentStatus status);

// Quality flags, OR-ed in Segmentation::flags.
enum SegmentFlag : uint32_t {
  kFlagEmpty = 1u << 0,            // no person
  kFlagTouchesBorder = 1u << 1,    // the silhouette is cut by the image border
  kFlagSeveralBlobs = 1u << 2,     // other large blobs besides the person
  kFlagImplausibleArea = 1u << 3,  // area fraction outside [minAreaFraction, maxAreaFraction]
  kFlagJoinedPieces = 1u << 4,     // pieces split by key-coloured bands were joined
  kFlagKeyLikeClothes = 1u << 5,   // clothes close to the key: a tighter or dark try was
                                   // kept, or dark notches of the key's hue were filled
  kFlagCameApart = 1u << 6,        // the person fell into pieces: the largest one is kept
  kFlagNoisy = 1u << 7,            // a noisy image: smoothed before keying, the rim less exact
};

// One segmented frame. Pixel coordinates: OpenCV's (x = column, y = row).
struct Segmentation {
  SegmentStatus status = SegmentStatus::kBadInput;
  uint32_t flags = 0;
  std::string reason;  // human-readable; "ok" when nothing is wrong
  cv::Mat mask;        // CV_8U, 255 = person, image size (all 0 when there is none)
  cv::Mat alpha;       // CV_8U soft alpha when computeAlpha (0 = key .. 255 = subject)
  cv::Mat despilled;   // CV_8UC3 BGR when despill
  // Outer border of the person: ordered, closed, 8-connected pixels of the mask (OpenCV's
  // border following; starts at the top-most, then left-most pixel).
  std::vector<cv::Point> chain;
  std::vector<uint8_t> chainCode;  // Freeman code of `chain` (see chain.hpp)
  cv::Rect bbox;                   // of the mask
  int area = 0;                    // mask pixels
  cv::Vec3b keyColour{0, 0, 0};    // BGR key used (chroma key)
  int blobs = 0;                   // seeded blobs of at least minBlobAreaPx

  bool hasPerson() const { return status == SegmentStatus::kOk; }
};

// Holds the key tables, the clean plate and scratch buffers, so repeated frames allocate
// little. Not thread-safe: one Segmenter per thread (the node keeps one per view).
class Segmenter {
 public:
  // Aborts on invalid options: check user-supplied ones with validate() first.
  explicit Segmenter(const SegmenterOptions& options = {});
  ~Segmenter();
  Segmenter(Segmenter&&) noexcept;
  Segmenter& operator=(Segmenter&&) noexcept;

  const SegmenterOptions& options() const;

  // A background-only image of the studio: needed for kPlateDifference and KeyMode::kPlate.
  Status setCleanPlate(const cv::Mat& bgr);

  // Segments one BGR8 image. Never fails on bad input: `out->status` says what happened.
  void segment(const cv::Mat& bgr, Segmentation* out);

  // Soft foreground score of one colour under the current key, 0 (key) .. 1 (grey or
  // farther); the quantity the thresholds apply to.
  double chromaScore(cv::Vec3b bgr) const;
  cv::Vec3b currentKey() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Robust key colour of an image: the mode of the chromaticity of the pixels in a border
// strip `borderPx` wide (or of the whole image when borderPx <= 0), then the mean BGR of the
// pixels near that mode. Fails when too few pixels are bright and saturated enough.
// `strip`, when given, receives the pixels of the strip that were looked at.
Result<cv::Vec3b> estimateKeyColour(const cv::Mat& bgr, int borderPx, double minSaturation = 0.08,
                                    std::vector<cv::Vec3b>* strip = nullptr);

// The pixels of the border strip estimateKeyColour looks at (`strip` is cleared first; empty
// for an image that is not BGR8).
void borderStrip(const cv::Mat& bgr, int borderPx, std::vector<cv::Vec3b>* strip);

// Normalised chroma distance of `bgr` from `key` (see the top of this file).
double chromaDistance(cv::Vec3b bgr, cv::Vec3b key, double darkBias = 4.0);

// Limits the key's dominant channel to the largest of the other two inside `region`
// (CV_8U, non-zero = despill), in place.
void despillInPlace(cv::Mat& bgr, const cv::Mat& region, cv::Vec3b key);

}  // namespace modelcap
