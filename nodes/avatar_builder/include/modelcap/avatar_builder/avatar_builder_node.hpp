// modelcap-avatar-builder: silhouettes, body features and images of four views in, the
// person's avatar out (paper sections 2.3-2.5; the method is in
// common/avatar/include/modelcap/avatar/builder.hpp).
//
// Topics (relative to the node's namespace), for each view V of the `views` parameter:
//   in:  camera/V/calibration  modelcap.msgs.CameraCalibration, latched
//   in:  silhouette/V          modelcap.msgs.Silhouette
//   in:  features/V            modelcap.msgs.BodyFeatures
//   in:  camera/V/image        modelcap.msgs.Image (with use_images, the default: the texture)
//   in:  avatar/rebuild        modelcap.msgs.Header: build again from the next complete set
//   out: avatar                modelcap.msgs.Avatar, latched
//
// Frame sets: the messages of one moment (header.seq and header.stamp_ns) are gathered by
// the shared FrameSetSync (common/graph/frame_sync.hpp); a set is complete when every view
// has its silhouette, its features and (use_images) its image. A set still incomplete when
// `pending_sets` newer ones have started is dropped with a warning naming what it missed.
//
// When: the first complete set is built. An OK or PARTIAL avatar is published and kept
// (later sets are not built, so a video costs nothing after the capture pose) until a
// message on avatar/rebuild asks for a new one; a FAILED one is published (once per reason,
// so a user sees why) and the next complete set is tried. A rebuild that fails leaves the
// good avatar latched and is said in the log. With rebuild_each_set every
// complete set is built and published.
//
// The logic (AvatarBuilderLogic) needs no sockets; runAvatarBuilderNode() wires it to a Node.
// Output is a function of the input messages alone (no clock), so a replay is byte-identical.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "avatar.pb.h"
#include "features.pb.h"
#include "image.pb.h"
#include "modelcap/avatar/builder.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/graph/frame_sync.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"
#include "silhouette.pb.h"

namespace modelcap {

struct AvatarBuilderNodeOptions {
  std::vector<std::string> views{"front", "left", "back", "right"};
  AvatarBuilderOptions builder;
  int pendingSets = 4;    // incomplete sets held; >= 1
  bool useImages = true;  // wait for camera/<view>/image and texture from it
  bool rebuildEachSet = false;
  int pngCompression = 3;  // the atlas PNG, 0..9

  Status validate() const;
};

// Declares the node's parameters on `params` and returns the options they give.
Result<AvatarBuilderNodeOptions> declareAvatarBuilderParams(ParamSet& params);

class AvatarBuilderLogic {
 public:
  static Result<std::unique_ptr<AvatarBuilderLogic>> create(
      const AvatarBuilderNodeOptions& options);

  // What to publish, if anything, and what to tell the log.
  struct Output {
    std::optional<msgs::Avatar> avatar;
    std::vector<std::string> warnings;
  };

  void onCalibration(const std::string& view, const msgs::CameraCalibration& calibration,
                     std::vector<std::string>* warnings);
  Output onSilhouette(const std::string& view, const msgs::Silhouette& silhouette);
  Output onFeatures(const std::string& view, const msgs::BodyFeatures& features);
  Output onImage(const std::string& view, const msgs::Image& image);
  // The next complete set is built, even after an OK avatar.
  void requestRebuild() { wantBuild_ = true; }

  const AvatarBuilderNodeOptions& options() const { return options_; }
  size_t pendingSets() const { return sync_.pending(); }
  int builds() const { return builds_; }
  bool hasAvatar() const { return built_; }

 private:
  using Item = std::variant<msgs::Silhouette, msgs::BodyFeatures, msgs::Image>;
  enum Kind : size_t { kSilhouette = 0, kFeatures = 1, kImage = 2, kKinds = 3 };

  explicit AvatarBuilderLogic(const AvatarBuilderNodeOptions& options);
  Output add(const std::string& view, Kind kind, const msgs::Header& header, Item item);
  // Builds one complete set; fills `out` with what to publish.
  void build(const FrameSetSync<Item>::Set& set, Output* out);

  AvatarBuilderNodeOptions options_;
  AvatarBuilder builder_;
  FrameSetSync<Item> sync_;
  std::vector<std::optional<Camera>> cameras_;  // by view index
  std::vector<std::string> calibrationErrors_;
  bool wantBuild_ = true;
  bool built_ = false;
  int builds_ = 0;
  std::string lastFailure_;
};

// Subscribes and advertises the topics on `node` and runs the loop; returns the exit code.
int runAvatarBuilderNode(Node& node, const AvatarBuilderNodeOptions& options);

}  // namespace modelcap
