// modelcap-feature-detector: silhouettes in, body features out (paper section 2.3).
//
// Topics (relative to the node's namespace), for each view V of the `views` parameter:
//   in:  silhouette/V            modelcap.msgs.Silhouette
//   in:  camera/V/calibration    modelcap.msgs.CameraCalibration, latched
//   in:  camera/V/image          modelcap.msgs.Image (when use_images is set, the default):
//                                side views find the near arm's outline on the torso in it.
//                                Subscribed only for views that may be side views: set by
//                                `roles`, else named left/right, or of no known role yet
//                                (their role comes with the calibration; front and back
//                                images are then dropped on arrival). So front and back
//                                images stay off the network when the views are named or
//                                their roles set.
//   out: features/V              modelcap.msgs.BodyFeatures, one per silhouette received,
//                                even when nothing could be found (status and reason say why)
//
// Frame sets: the silhouettes (and images) of one set share header.seq and header.stamp_ns.
// A set starts with its first silhouette and is detected once every view has sent its
// silhouette and, with use_images, every side view with a person has its image (or a newer
// image of that view came instead: that one was lost), all views together, so the side
// views' part limits and near arms come from the front/back view through the calibrations.
// Images wait in a small buffer per view (they usually come before their silhouettes), so an
// image starts no set. A set still waiting when `pending_sets` newer sets have started is
// detected with what it has (the reasons say what was missing); a silhouette of a set that
// was already detected, or a second one of a view within a set, is detected on its own; a
// late or second image is dropped. So nothing waits longer than `pending_sets` sets and at
// most `pending_sets` sets are held; a set that waited leaves after newer complete ones (the
// outputs are then out of seq order, each set's views together). A set that is still incomplete when the stream ends is
// not published. Without camera images (silhouettes from elsewhere) set use_images=false, or
// every set waits for `pending_sets` newer ones.
//
// View roles (front/back/left/right) come from the calibration (viewRoleOf) unless the
// `roles` parameter sets them; without either, a view named like a role takes that role
// (with a note in the reason); otherwise its features are BAD_INPUT with a reason.
//
// The logic (FeatureDetectorLogic) needs no sockets; runFeatureDetectorNode() wires it to a
// Node. Output is a function of the input messages alone (no clock), so a replay is
// byte-identical.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "features.pb.h"
#include "image.pb.h"
#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/features/features.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"
#include "silhouette.pb.h"

namespace modelcap {

struct FeatureDetectorNodeOptions {
  std::vector<std::string> views{"front", "left", "back", "right"};
  // Roles set by hand, by view name; views not named here take the calibration's.
  std::map<std::string, ViewRole> roles;
  FeatureOptions features;
  // How many newer sets a waiting set waits for: then it is detected with what it has. So at
  // most this many sets are held. Also sizes the image buffer (2 * pendingSets + 2 per view).
  // >= 1.
  int pendingSets = 4;
  int pngCompression = 1;   // 0..9 for labels_png
  bool bestEffort = false;  // QoS of the silhouette and image subscriptions and the features
  // Also subscribe to camera/<view>/image: side views find the near arm's outline in the
  // colour image (FeatureOptions::armEdgeSearch); a set waits for its side views' images too.
  bool useImages = true;

  Status validate() const;
};

// Declares the node's parameters on `params` and returns the options they give.
Result<FeatureDetectorNodeOptions> declareFeatureDetectorParams(ParamSet& params);

// "front:front,left:left" -> {front: kFront, left: kLeft}; errors name the bad entry.
Result<std::map<std::string, ViewRole>> parseViewRoles(const std::string& text);

// Message conversions.
msgs::BodyFeatures::Status toProto(FeatureStatus status);
// Fills `msg` from one view's features (labels as an 8-bit PNG at `pngCompression`).
void toBodyFeaturesMessage(const ViewFeatures& features, const msgs::Header& header, int width,
                           int height, int chainLength, int pngCompression,
                           msgs::BodyFeatures* msg);
// Reads labels_png back (CV_8U BodyPart values; empty Mat when there are none).
Result<cv::Mat> decodeBodyFeaturesLabels(const msgs::BodyFeatures& msg);
// Reads a BodyFeatures message back (the points it carries, limits, labels, spans, status).
// Fails on an unknown role or landmark name or labels that do not decode.
Result<ViewFeatures> fromBodyFeaturesMessage(const msgs::BodyFeatures& msg);

// A picture for people: `bgr` (the camera image, or black when empty) with the parts tinted
// in partColour, the border chain coloured by part, the landmarks and limits (drawFeatures)
// and a caption (view, role, status, flags, reason) under it. The picture is `features`' image,
// cut to `crop` when that is not empty.
cv::Mat drawFeatureOverlay(const cv::Mat& bgr, const msgs::Silhouette& silhouette,
                           const msgs::BodyFeatures& features, cv::Rect crop = {});

class FeatureDetectorLogic {
 public:
  static Result<FeatureDetectorLogic> create(const FeatureDetectorNodeOptions& options);

  // One message to publish on features/<views[viewIndex]>.
  struct Output {
    size_t viewIndex = 0;
    msgs::BodyFeatures features;
  };

  // A calibration of `view` (camera/<view>/calibration). A bad one is remembered as an
  // error and named in that view's reasons until a good one arrives. Returns the sets that a
  // change of the view's role completed.
  std::vector<Output> onCalibration(const std::string& view,
                                    const msgs::CameraCalibration& calibration);
  // A silhouette of `view`: returns the features to publish now (none while its set waits
  // for the other views or its images), in set order, each set's views in `views` order.
  std::vector<Output> onSilhouette(const std::string& view, const msgs::Silhouette& silhouette);
  // The camera image of `view` (with use_images): kept for the set it belongs to (by
  // header.seq and header.stamp_ns); returns the sets it completes. Ignored without
  // use_images, for views that are not side views, and when its set was already detected
  // or the image is a second one.
  std::vector<Output> onImage(const std::string& view, const msgs::Image& image);
  // Detects every pending set with what it has (end of a stream, shutdown).
  std::vector<Output> flush();

  const FeatureDetectorNodeOptions& options() const { return options_; }
  // Whether the node subscribes to camera/<view>/image (use_images, and the view may be a
  // side view: see the topics above). Fixed at create().
  bool subscribesImage(const std::string& view) const;
  size_t pendingSets() const { return pending_.size(); }
  // The role used for `view` now and where it came from ("set", "calibration", "name"), or
  // nullopt when none is known.
  std::optional<ViewRole> roleOf(const std::string& view, std::string* source = nullptr) const;

 private:
  struct SetKey {
    uint64_t seq = 0;
    int64_t stampNs = 0;
    bool operator==(const SetKey& o) const { return seq == o.seq && stampNs == o.stampNs; }
  };
  struct PendingSet {
    SetKey key;
    uint64_t started = 0;                        // sets started before it, counting it
    std::map<size_t, msgs::Silhouette> byView;  // view index -> silhouette
  };
  // What a pending set still waits for (view names).
  struct Missing {
    std::vector<std::string> silhouettes, images;
    bool empty() const { return silhouettes.empty() && images.empty(); }
    // "no silhouette from left; no image from right"
    std::string text() const;
  };
  struct CameraState {
    std::optional<Camera> camera;
    std::string error;  // last calibration error, empty when fine
  };

  // Detects the silhouettes of one set (view index -> silhouette) of `key`, with the side
  // views' images from the buffer; `note` is appended to every reason (empty: none).
  std::vector<Output> detectSet(const SetKey& key,
                                const std::map<size_t, msgs::Silhouette>& byView,
                                const std::string& note);
  // Starts a set for `key`; first detects, into `out`, the sets that have waited for
  // pending_sets newer ones.
  PendingSet& startSet(const SetKey& key, std::vector<Output>* out);
  // Marks `set` (no longer pending) done and detects it into `out`, `note` on every view.
  void finishSet(const PendingSet& set, const std::string& note, std::vector<Output>* out);
  // Detects, into `out`, every pending set that has all it waits for, oldest first.
  void detectComplete(std::vector<Output>* out);
  void rememberDone(const SetKey& key);
  bool isDone(const SetKey& key) const;
  PendingSet* findPending(const SetKey& key);
  // Whether view `index` gives the detector its image (subscribed, and a side view now).
  bool usesImage(size_t index) const;
  // The buffered image of view `index` for `key`, or null.
  const msgs::Image* imageFor(size_t index, const SetKey& key) const;
  // What `set` still waits for; empty when it is complete.
  Missing missing(const PendingSet& set) const;
  // The note of a set detected while it was incomplete, "Its frame set ... was incomplete
  // (...) <when>." (with `advise`, the way out when images are missing); empty when nothing
  // is missing.
  std::string incompleteNote(const PendingSet& set, const std::string& when, bool advise) const;
  // Images kept per view: 2 * pending_sets + 2.
  size_t imageBufferSize() const { return 2 * static_cast<size_t>(options_.pendingSets) + 2; }

  FeatureDetectorNodeOptions options_;
  FeatureDetector detector_;
  std::map<std::string, size_t> viewIndex_;
  std::vector<CameraState> cameras_;  // by view index
  std::vector<bool> imageSubscribed_;  // by view index
  std::deque<PendingSet> pending_;    // oldest first
  uint64_t started_ = 0;              // sets started so far
  // Per view: the latest images, oldest first, at most 2 * pending_sets + 2; the newest seq
  // seen and the newest seq dropped from the buffer (-1: none).
  std::vector<std::deque<std::pair<SetKey, msgs::Image>>> images_;
  std::vector<int64_t> newestImage_, evictedImage_;
  std::deque<SetKey> done_;           // recently detected sets, bounded
};

// Subscribes and advertises every view's topics on `node` and runs the loop; returns the
// node's exit code (after spin()).
int runFeatureDetectorNode(Node& node, const FeatureDetectorNodeOptions& options);

}  // namespace modelcap
