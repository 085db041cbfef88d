// modelcap-segmenter: camera images in, silhouettes out (paper sections 2.2-2.3).
//
// Topics (relative to the node's namespace), for each view V of the `views` parameter:
//   in:  camera/V/image              modelcap.msgs.Image (bgr8, rgb8, bgra8, rgba8, png, jpeg)
//   out: silhouette/V                modelcap.msgs.Silhouette, one per image, even on failure
//   out: camera/V/image_despilled    modelcap.msgs.Image bgr8 (when `despill` is set)
// The logic (SegmenterLogic) needs no sockets; run() wires it to a Node.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "image.pb.h"
#include "modelcap/core/status.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "silhouette.pb.h"

namespace modelcap {

struct SegmenterNodeOptions {
  std::vector<std::string> views{"front", "left", "back", "right"};
  SegmenterOptions segmenter;
  // Clean plate per view: a path where "{view}" is replaced by the view name. Needed for
  // key mode "plate" and method "plate_difference"; empty = none.
  std::string platePath;
  bool publishDespilled = false;  // camera/V/image_despilled (sets segmenter.despill)
  bool publishPoints = false;     // also fill Silhouette.chain_points
  int pngCompression = 1;         // 0..9 for mask_png (1: fast)
  bool bestEffort = false;        // QoS of the image subscriptions and silhouettes

  Status validate() const;
};

// Declares the node's parameters on `params` and returns the options they give (defaults
// for what is not overridden). Errors (unknown key mode, ...) are returned as a Status.
Result<SegmenterNodeOptions> declareSegmenterParams(ParamSet& params);

// Decodes an Image message to BGR8 (raw bgr8/rgb8/bgra8/rgba8 honouring `step`, or png/jpeg
// bytes). Fails with a message on an unknown encoding, a zero or absurd size, short data.
Result<cv::Mat> decodeImage(const msgs::Image& image);
// The same with the pixels or file bytes in `data` (the image's own data field is not read):
// an Image whose data a subscriber borrowed (BorrowBytes) is decoded where it arrived.
Result<cv::Mat> decodeImage(const msgs::Image& image, std::string_view data);

// Fills `msg` from a segmentation (mask as PNG, chain, box, status).
void toSilhouetteMessage(const Segmentation& seg, const msgs::Header& header, int width, int height,
                         const std::string& keyMode, bool withPoints, int pngCompression,
                         msgs::Silhouette* msg);
// Reads the mask of a Silhouette back (CV_8U, 0/255; all 0 when it has no person).
Result<cv::Mat> decodeSilhouetteMask(const msgs::Silhouette& msg);
// Reads the border chain of a Silhouette back from its start and Freeman code.
Result<std::vector<cv::Point>> decodeSilhouetteChain(const msgs::Silhouette& msg);

// One Segmenter per view; process() never fails: problems end up in the message's status.
class SegmenterLogic {
 public:
  // Loads the clean plates when platePath is set; fails on invalid options or plates.
  static Result<SegmenterLogic> create(const SegmenterNodeOptions& options);

  struct Output {
    msgs::Silhouette silhouette;
    std::optional<msgs::Image> despilled;
  };
  // `view` is the view the image came from (used when its frame_id is empty).
  Output process(const std::string& view, const msgs::Image& image);
  // The same with the image's data in `data` (see decodeImage).
  Output process(const std::string& view, const msgs::Image& image, std::string_view data);

  const SegmenterNodeOptions& options() const { return options_; }

 private:
  SegmenterNodeOptions options_;
  std::map<std::string, Segmenter> segmenters_;
  std::string keyModeName_;
  Segmentation scratch_;
};

// Subscribes and advertises every view's topics on `node` and processes images in its loop.
// Returns the node's exit code (after spin()).
int runSegmenterNode(Node& node, const SegmenterNodeOptions& options);

}  // namespace modelcap
